//! Density images: a 2-D histogram of points (a bifurcation diagram's section points against its
//! parameter), accumulated point by point in bounded memory, drawn as a PNG with a log colour
//! scale, and written as a sparse CSV of its counts. The histogram's layers (a ramp up and down)
//! are drawn in their own colours over each other. Every plotters call of it lives here. No WGSL
//! twin.

use crate::error::{Error, Result};
use crate::output::AtomicFile;
use plotters::prelude::*;
use std::path::Path;

/// A 2-D histogram over the box `x` × `y`: `nx` columns whose centres span `x` (a column per
/// parameter value when the parameter's values are as many and evenly spaced), and `ny` rows
/// of equal height over `y`.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    pub nx: usize,
    pub ny: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// Row-major counts, row 0 at the bottom (`y.0`).
    pub counts: Vec<u64>,
    /// Points added, and those that fell outside the box (or were not finite).
    pub total: u64,
    pub outside: u64,
}

impl Histogram {
    pub fn new(nx: usize, ny: usize, x: (f64, f64), y: (f64, f64)) -> Histogram {
        Histogram {
            nx,
            ny,
            x,
            y,
            counts: vec![0; nx * ny],
            total: 0,
            outside: 0,
        }
    }

    /// The column of parameter value `x`: the nearest column centre.
    pub fn column(&self, x: f64) -> Option<usize> {
        let w = self.x.1 - self.x.0;
        let f = if w > 0.0 {
            (x - self.x.0) / w * (self.nx - 1) as f64
        } else {
            0.0
        };
        let i = f.round();
        (x.is_finite() && i >= 0.0 && i < self.nx as f64).then_some(i as usize)
    }

    /// The row of `y`.
    pub fn row(&self, y: f64) -> Option<usize> {
        let f = (y - self.y.0) / (self.y.1 - self.y.0) * self.ny as f64;
        let j = f.floor();
        (y.is_finite() && j >= 0.0 && j < self.ny as f64).then_some(j as usize)
    }

    /// Widens the y range until it holds `y`, doubling its span towards `y` each time and
    /// merging pairs of rows (a row then covers twice the span): the counts stay exact, the
    /// resolution halves per doubling. At most 60 doublings; false if `y` is not finite.
    pub fn grow_to(&mut self, y: f64) -> bool {
        if !y.is_finite() {
            return false;
        }
        let mut n = 0;
        while !(y >= self.y.0 && y < self.y.1) && n < 60 {
            let w = self.y.1 - self.y.0;
            let up = y >= self.y.1;
            let mut c = vec![0u64; self.counts.len()];
            for j in 0..self.ny {
                let nj = if up { j / 2 } else { (self.ny + j) / 2 };
                for i in 0..self.nx {
                    c[nj * self.nx + i] += self.counts[j * self.nx + i];
                }
            }
            self.counts = c;
            self.y = if up {
                (self.y.0, self.y.1 + w)
            } else {
                (self.y.0 - w, self.y.1)
            };
            n += 1;
        }
        y >= self.y.0 && y < self.y.1
    }

    /// The histogram cut to its occupied rows and a margin of `pad` of their span on each side
    /// (within the current range): the rows keep their height, so nothing is rebinned.
    pub fn crop_rows(&self, pad: f64) -> Histogram {
        let occupied = |j: usize| {
            self.counts[j * self.nx..(j + 1) * self.nx]
                .iter()
                .any(|&c| c > 0)
        };
        let (Some(lo), Some(hi)) = (
            (0..self.ny).find(|&j| occupied(j)),
            (0..self.ny).rev().find(|&j| occupied(j)),
        ) else {
            return self.clone();
        };
        let m = ((hi + 1 - lo) as f64 * pad).ceil() as usize;
        let (lo, hi) = (lo.saturating_sub(m), (hi + m).min(self.ny - 1));
        let h = (self.y.1 - self.y.0) / self.ny as f64;
        let ny = hi + 1 - lo;
        Histogram {
            nx: self.nx,
            ny,
            x: self.x,
            y: (self.y.0 + lo as f64 * h, self.y.0 + (hi + 1) as f64 * h),
            counts: self.counts[lo * self.nx..(hi + 1) * self.nx].to_vec(),
            total: self.total,
            outside: self.outside,
        }
    }

    /// The histogram on another y range of the same rows, each row's counts moved to the row
    /// holding its centre (to put layers of one figure in one box; a range that contains this
    /// one loses nothing).
    pub fn rebin_rows(&self, y: (f64, f64)) -> Histogram {
        let mut out = Histogram::new(self.nx, self.ny, self.x, y);
        (out.total, out.outside) = (self.total, self.outside);
        for j in 0..self.ny {
            let (_, cy) = self.centre(0, j);
            match out.row(cy) {
                Some(nj) => {
                    for i in 0..self.nx {
                        out.counts[nj * self.nx + i] += self.counts[j * self.nx + i];
                    }
                }
                None => {
                    out.outside += self.counts[j * self.nx..(j + 1) * self.nx]
                        .iter()
                        .sum::<u64>()
                }
            }
        }
        out
    }

    /// Counts one point, first widening the y range to hold it ([`Histogram::grow_to`]).
    pub fn add_growing(&mut self, x: f64, y: f64) {
        self.grow_to(y);
        self.add(x, y);
    }

    /// Counts one point.
    pub fn add(&mut self, x: f64, y: f64) {
        self.total += 1;
        match (self.column(x), self.row(y)) {
            (Some(i), Some(j)) => self.counts[j * self.nx + i] += 1,
            _ => self.outside += 1,
        }
    }

    /// The centre of column `i` and of row `j`.
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        let cx = if self.nx > 1 {
            self.x.0 + (self.x.1 - self.x.0) * i as f64 / (self.nx - 1) as f64
        } else {
            self.x.0
        };
        let cy = self.y.0 + (self.y.1 - self.y.0) * (j as f64 + 0.5) / self.ny as f64;
        (cx, cy)
    }

    /// The x range the columns cover (half a column beyond the outer centres).
    pub fn x_extent(&self) -> (f64, f64) {
        let w = self.x.1 - self.x.0;
        let half = if self.nx > 1 && w > 0.0 {
            0.5 * w / (self.nx - 1) as f64
        } else {
            0.5 * self.x.0.abs().max(1.0)
        };
        (self.x.0 - half, self.x.1 + half)
    }
}

/// One layer of a density image: its histogram, colour and legend name.
#[derive(Clone, Copy)]
pub struct Layer<'a> {
    pub hist: &'a Histogram,
    pub color: (u8, u8, u8),
    pub name: &'a str,
}

/// One panel: its layers (sharing their histograms' box), its y label and curves drawn over
/// the density (a theory's branches).
pub struct DensityPanel<'a> {
    pub y_label: String,
    pub layers: Vec<Layer<'a>>,
    pub curves: Vec<Curve>,
}

/// A polyline in the panel's data coordinates, solid or dashed, 2 pixels wide.
pub struct Curve {
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
    pub color: (u8, u8, u8),
}

/// Draws `curves` over the plotting area `area` whose data box is the first layer's: each
/// segment walked pixel by pixel (dashes of 8 pixels on, 6 off along the arc), clipped to the
/// area.
fn draw_curves(rgb: &mut [u8], width: u32, area: &PixelRange, panel: &DensityPanel) {
    let Some(h0) = panel.layers.first().map(|l| l.hist) else {
        return;
    };
    let (px, py) = area;
    let (x0, x1) = h0.x_extent();
    let (y0, y1) = h0.y;
    let (w, h) = ((px.end - px.start) as f64, (py.end - py.start) as f64);
    let to_px = |(x, y): (f64, f64)| {
        (
            px.start as f64 + (x - x0) / (x1 - x0) * w,
            py.end as f64 - (y - y0) / (y1 - y0) * h,
        )
    };
    for c in &panel.curves {
        let mut arc = 0.0f64;
        for seg in c.points.windows(2) {
            if !(seg[0].0.is_finite()
                && seg[0].1.is_finite()
                && seg[1].0.is_finite()
                && seg[1].1.is_finite())
            {
                continue;
            }
            let (a, b) = (to_px(seg[0]), to_px(seg[1]));
            let len = (b.0 - a.0).hypot(b.1 - a.1);
            let n = len.ceil().max(1.0) as usize;
            for k in 0..=n {
                let t = k as f64 / n as f64;
                let s = arc + t * len;
                if c.dashed && s % 14.0 >= 8.0 {
                    continue;
                }
                let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
                for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                    let (xi, yi) = ((x + dx - 0.5).floor() as i32, (y + dy - 0.5).floor() as i32);
                    if px.contains(&xi) && py.contains(&yi) {
                        let o = 3 * (yi as usize * width as usize + xi as usize);
                        rgb[o..o + 3].copy_from_slice(&[c.color.0, c.color.1, c.color.2]);
                    }
                }
            }
            arc += len;
        }
    }
}

/// What a density image shows: a main panel and, optionally, a shorter one beneath it on the
/// same x axis (a Lyapunov exponent against the parameter).
pub struct DensityPlot<'a> {
    pub title: String,
    pub params: String,
    pub x_label: String,
    pub main: DensityPanel<'a>,
    pub lower: Option<DensityPanel<'a>>,
    /// Pixel size of the main panel's plotting area and the lower panel's height (a histogram
    /// cut to fewer rows is stretched to them).
    pub size: (u32, u32),
    pub lower_height: u32,
}

const LEFT: u32 = 80;
const RIGHT: u32 = 30;
const TOP: u32 = 80;
const BOTTOM: u32 = 60;
/// Extra height of the lower panel beyond its histogram's rows.
const LOWER_GAP: u32 = 20;

/// The opacity of a bin of `c` points when the fullest bin has `max`: a log scale, from 0.2 for
/// one point to 1.
pub fn opacity(c: u64, max: u64) -> f64 {
    if c == 0 || max == 0 {
        return 0.0;
    }
    0.2 + 0.8 * (1.0 + c as f64).ln() / (1.0 + max as f64).ln()
}

type PixelRange = (std::ops::Range<i32>, std::ops::Range<i32>);

/// The axes of one panel on `area` (its caption `caption`), returning the plotting area's
/// pixel range.
fn axes<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &DensityPanel,
    x_label: &str,
    top: u32,
) -> std::result::Result<PixelRange, String>
where
    DB::ErrorType: 'static,
{
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let h0 = panel.layers[0].hist;
    let (x0, x1) = h0.x_extent();
    let (y0, y1) = h0.y;
    let mut ch = ChartBuilder::on(area)
        .margin_top(top)
        .margin_right(RIGHT)
        .x_label_area_size(BOTTOM)
        .y_label_area_size(LEFT)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    ch.configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 14))
        .x_label_formatter(&super::plot::tick_label)
        .y_label_formatter(&super::plot::tick_label)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(ch.plotting_area().get_pixel_range())
}

/// One pixel per bin (the plotting area is the histogram's size, or scaled to it), layer
/// composited over layer.
fn fill(rgb: &mut [u8], width: u32, area: &PixelRange, panel: &DensityPanel) {
    let (px, py) = area;
    let (w, h) = ((px.end - px.start) as usize, (py.end - py.start) as usize);
    for l in &panel.layers {
        let hist = l.hist;
        let max = hist.counts.iter().copied().max().unwrap_or(0);
        for r in 0..h {
            // Pixel row r from the top is histogram row ny − 1 − (scaled r).
            let j = hist.ny - 1 - (r * hist.ny / h.max(1)).min(hist.ny - 1);
            for q in 0..w {
                let i = (q * hist.nx / w.max(1)).min(hist.nx - 1);
                let a = opacity(hist.counts[j * hist.nx + i], max);
                if a == 0.0 {
                    continue;
                }
                let (xp, yp) = (px.start as usize + q, py.start as usize + r);
                let o = 3 * (yp * width as usize + xp);
                let c = [l.color.0, l.color.1, l.color.2];
                for k in 0..3 {
                    let old = rgb[o + k] as f64;
                    rgb[o + k] = (old * (1.0 - a) + c[k] as f64 * a).round() as u8;
                }
            }
        }
    }
}

/// Draws the image into an RGB buffer of `size` whose top `main_h` pixels hold the main panel.
fn draw(
    rgb: &mut [u8],
    size: (u32, u32),
    main_h: u32,
    p: &DensityPlot,
) -> std::result::Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (main_area, lower_area);
    {
        let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        root.draw(&Text::new(p.title.clone(), (15, 8), ("sans-serif", 24)))
            .map_err(|x| e(&x))?;
        root.draw(&Text::new(p.params.clone(), (15, 40), ("sans-serif", 16)))
            .map_err(|x| e(&x))?;
        let (upper, lower) = root.split_vertically(main_h);
        main_area = axes(&upper, &p.main, &p.x_label, TOP)?;
        lower_area = match &p.lower {
            Some(panel) => Some(axes(&lower, panel, &p.x_label, LOWER_GAP)?),
            None => None,
        };
        if p.main.layers.len() > 1 {
            for (k, l) in p.main.layers.iter().enumerate() {
                let c = RGBColor(l.color.0, l.color.1, l.color.2);
                let at = (size.0 as i32 - 160, 12 + 22 * k as i32);
                root.draw(&Rectangle::new(
                    [(at.0, at.1 + 3), (at.0 + 14, at.1 + 17)],
                    c.filled(),
                ))
                .map_err(|x| e(&x))?;
                root.draw(&Text::new(
                    l.name.to_string(),
                    (at.0 + 22, at.1),
                    ("sans-serif", 16),
                ))
                .map_err(|x| e(&x))?;
            }
        }
        root.present().map_err(|x| e(&x))?;
    }
    fill(rgb, size.0, &main_area, &p.main);
    draw_curves(rgb, size.0, &main_area, &p.main);
    if let (Some(a), Some(panel)) = (&lower_area, &p.lower) {
        fill(rgb, size.0, a, panel);
        draw_curves(rgb, size.0, a, panel);
    }
    Ok(())
}

/// Writes the density image as a PNG (atomically).
pub fn render_density(p: &DensityPlot, path: &Path) -> Result<()> {
    let width = p.size.0 + LEFT + RIGHT + 10;
    let main_h = p.size.1 + TOP + BOTTOM + 10;
    let lower_h = p
        .lower
        .as_ref()
        .map_or(0, |_| p.lower_height + LOWER_GAP + BOTTOM + 10);
    let size = (width, main_h + lower_h);
    let fail = |m: String| Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(m),
    };
    let mut rgb = vec![255u8; size.0 as usize * size.1 as usize * 3];
    draw(&mut rgb, size, main_h, p).map_err(fail)?;
    write_png(path, &rgb, size)
}

/// Writes an RGB8 image of `size` pixels (row-major, 3 bytes a pixel) as a PNG, atomically.
pub fn write_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<()> {
    let fail = |m: String| Error::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(m),
    };
    let mut file = AtomicFile::create(path)?;
    {
        use image::ImageEncoder;
        let mut w = std::io::BufWriter::new(file.writer());
        image::codecs::png::PngEncoder::new(&mut w)
            .write_image(rgb, size.0, size.1, image::ColorType::Rgb8)
            .map_err(|e| fail(e.to_string()))?;
        std::io::Write::flush(&mut w).map_err(|e| Error::Io {
            path: path.display().to_string(),
            source: e,
        })?;
    }
    file.commit()
}

/// Writes the non-empty bins of every layer as CSV: `layer`, the parameter column's bin centre
/// (named `x_name`), the y bin centre (`y`), `count`.
pub fn write_counts(layers: &[Layer], x_name: &str, path: &Path) -> Result<()> {
    let header = ["layer", x_name, "y", "count"];
    let mut csv = crate::output::csv_out::CsvSink::new(&header, Some(path))?;
    for l in layers {
        let h = l.hist;
        for j in 0..h.ny {
            for i in 0..h.nx {
                let c = h.counts[j * h.nx + i];
                if c > 0 {
                    let (cx, cy) = h.centre(i, j);
                    csv.write_record([
                        l.name.to_string(),
                        format!("{cx:.9e}"),
                        format!("{cy:.9e}"),
                        c.to_string(),
                    ])?;
                }
            }
        }
    }
    csv.finish().map(|_| ())
}
