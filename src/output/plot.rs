//! Figures: panels of line and point series drawn natively with plotters, written as PNG and SVG.
//! Every plotters call lives here; `reproduce` only describes what to draw. Files appear
//! atomically (drawn to a temporary name in the destination folder, then renamed). No WGSL twin.

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Solid,
    Dashed,
    Dotted,
    /// Markers of this pixel radius: open circles, filled circles, or crosses.
    Open(u32),
    Filled(u32),
    Cross(u32),
    /// Filled rectangles of this width and height in data units, centred on the points (maps).
    Cell(f64, f64),
}

/// One series: a polyline or a set of markers.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: Option<String>,
    pub style: Style,
    pub color: (u8, u8, u8),
    pub width: u32,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(
        label: Option<&str>,
        style: Style,
        color: (u8, u8, u8),
        points: Vec<(f64, f64)>,
    ) -> Self {
        Series {
            label: label.map(String::from),
            style,
            color,
            width: 2,
            points,
        }
    }
}

/// An arrow: from, to (data coordinates) and its RGB colour.
pub type Arrow = ((f64, f64), (f64, f64), (u8, u8, u8));

/// One panel (axes).
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Arrows (from, to, colour) in data coordinates.
    pub arrows: Vec<Arrow>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Text lines drawn in the panel's top-left corner.
    pub notes: Vec<String>,
    /// Where the legend goes; `None`: no legend.
    pub legend: Option<Legend>,
}

/// Legend position.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legend {
    UpperLeft,
    UpperMiddle,
    UpperRight,
    LowerLeft,
    LowerRight,
    LowerMiddle,
    /// Of the six places above, the first (in `BEST_ORDER`) whose box covers the fewest of the
    /// panel's points (the markers and the lines' vertices).
    Best,
}

/// The places `Legend::Best` tries, in order of preference.
const BEST_ORDER: [Legend; 6] = [
    Legend::UpperLeft,
    Legend::UpperRight,
    Legend::UpperMiddle,
    Legend::LowerRight,
    Legend::LowerLeft,
    Legend::LowerMiddle,
];

/// The legend's box (left, top, right, bottom) at `pos` in a plotting area of `area` pixels, for
/// a legend of `dim` pixels, as plotters lays it out (5 pixels from the area's edges).
fn legend_box(pos: Legend, dim: (i32, i32), area: (i32, i32)) -> (i32, i32, i32, i32) {
    let left = match pos {
        Legend::UpperLeft | Legend::LowerLeft => 5,
        Legend::UpperMiddle | Legend::LowerMiddle => (area.0 - dim.0) / 2,
        _ => area.0 - dim.0 - 5,
    };
    let top = match pos {
        Legend::UpperLeft | Legend::UpperMiddle | Legend::UpperRight | Legend::Best => 5,
        _ => area.1 - dim.1 - 5,
    };
    (left, top, left + dim.0, top + dim.1)
}

/// Where `Legend::Best` puts a legend of `dim` pixels in an area of `area` pixels over the
/// points `pts` (pixels from the area's top left; a point within `pad` pixels of the box counts
/// as covered): the first place of `BEST_ORDER` that covers the fewest.
fn best_legend(pts: &[(i32, i32)], dim: (i32, i32), area: (i32, i32), pad: i32) -> Legend {
    let covered = |pos: Legend| {
        let (l, t, r, b) = legend_box(pos, dim, area);
        pts.iter()
            .filter(|&&(x, y)| x >= l - pad && x <= r + pad && y >= t - pad && y <= b + pad)
            .count()
    };
    let mut best = (BEST_ORDER[0], covered(BEST_ORDER[0]));
    for &pos in &BEST_ORDER[1..] {
        let n = covered(pos);
        if n < best.1 {
            best = (pos, n);
        }
    }
    best.0
}

/// A series' marker in its legend entry at `(x, y)`: its point style, or a piece of its line.
fn legend_marker<DB: DrawingBackend>(
    style: Style,
    col: RGBColor,
    (x, y): (i32, i32),
) -> DynElement<'static, DB, (i32, i32)> {
    match style {
        Style::Open(r) => Circle::new((x + 10, y), r.max(3) as i32, col.stroke_width(1)).into_dyn(),
        Style::Filled(r) => Circle::new((x + 10, y), r.max(3) as i32, col.filled()).into_dyn(),
        Style::Cross(r) => Cross::new((x + 10, y), r.max(3) as i32, col.stroke_width(2)).into_dyn(),
        Style::Cell(..) => {
            Rectangle::new([(x + 4, y - 5), (x + 16, y + 5)], col.filled()).into_dyn()
        }
        Style::Solid => PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)).into_dyn(),
        Style::Dashed => PathElement::new(vec![(x, y), (x + 7, y)], col.stroke_width(2)).into_dyn(),
        Style::Dotted => PathElement::new(vec![(x, y), (x + 2, y)], col.stroke_width(2)).into_dyn(),
    }
}

/// Where plotters draws a legend of `labels` in `font`, asked at `pos` (`Legend::Best`
/// resolved over the points `drawn`, in pixels of a plotting area of `area` pixels).
fn legend_place(
    pos: Legend,
    labels: &[String],
    drawn: &[(i32, i32)],
    area: (u32, u32),
    font: &FontDesc,
) -> std::result::Result<SeriesLabelPosition, String> {
    let pos = if pos == Legend::Best {
        // The legend's size as plotters' series labels compute it (text, 30 pixels for the
        // markers, margins of 10).
        let style: TextStyle = font.clone().into();
        let mut text = MultiLineText::<(i32, i32), &str>::new((0, 0), &style);
        for l in labels {
            text.push_line(l.as_str());
        }
        let (w, h) = text.estimate_dimension().map_err(|x| x.to_string())?;
        best_legend(drawn, (w + 50, h + 20), (area.0 as i32, area.1 as i32), 4)
    } else {
        pos
    };
    Ok(match pos {
        Legend::UpperLeft | Legend::Best => SeriesLabelPosition::UpperLeft,
        Legend::UpperMiddle => SeriesLabelPosition::UpperMiddle,
        Legend::UpperRight => SeriesLabelPosition::UpperRight,
        Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
        Legend::LowerRight => SeriesLabelPosition::LowerRight,
        Legend::LowerMiddle => SeriesLabelPosition::LowerMiddle,
    })
}

/// A figure: a title, a line of parameters, and panels on a grid.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub params: String,
    pub panels: Vec<Panel>,
    pub cols: usize,
    pub panel_size: (u32, u32),
}

impl Figure {
    /// Pixel size of the whole figure.
    pub fn size(&self) -> (u32, u32) {
        let rows = self.panels.len().div_ceil(self.cols) as u32;
        (
            self.panel_size.0 * self.cols as u32,
            self.panel_size.1 * rows + HEADER,
        )
    }
}

const HEADER: u32 = 70;

/// An axis tick's label: plotters' own text, without the sign of a zero (a tick computed as
/// −1e-17, or −0.0, reads "0.0", not "-0.0").
pub(crate) fn tick_label(v: &f64) -> String {
    use plotters::coord::ranged1d::ValueFormatter;
    let s = plotters::coord::types::RangedCoordf64::format(v);
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn bounds(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &p.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xs = (xs.0.min(x), xs.1.max(x));
                ys = (ys.0.min(y), ys.1.max(y));
            }
        }
    }
    let pad = |r: (f64, f64)| {
        if !r.0.is_finite() {
            return (0.0, 1.0);
        }
        let w = (r.1 - r.0).max(1e-12 * r.0.abs().max(1.0));
        (r.0 - 0.04 * w, r.1 + 0.04 * w)
    };
    (p.x_range.unwrap_or(pad(xs)), p.y_range.unwrap_or(pad(ys)))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let ((x0, x1), (y0, y1)) = bounds(p);
    let mut ch = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    ch.configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 14))
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|x| e(&x))?;
    let inside = |&(x, y): &(f64, f64)| {
        x >= x0 && x <= x1 && y >= y0 && y <= y1 && x.is_finite() && y.is_finite()
    };
    let mut labelled = std::collections::HashSet::new();
    let mut labels: Vec<String> = Vec::new();
    // The points drawn, in pixels from the plotting area's top left (for `Legend::Best`).
    let base = ch.plotting_area().get_base_pixel();
    let mut drawn: Vec<(i32, i32)> = Vec::new();
    for s in &p.series {
        let col = rgb(s.color);
        let st = ShapeStyle::from(col).stroke_width(s.width);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite())
            .collect();
        if p.legend == Some(Legend::Best) {
            drawn.extend(pts.iter().filter(|q| inside(q)).map(|q| {
                let (x, y) = ch.backend_coord(q);
                (x - base.0, y - base.1)
            }));
        }
        // Lines are cut where they leave the axes (pieces inside are drawn separately).
        let pieces = |pts: Vec<(f64, f64)>| -> Vec<Vec<(f64, f64)>> {
            let mut out: Vec<Vec<(f64, f64)>> = vec![vec![]];
            for q in pts {
                if inside(&q) {
                    out.last_mut().unwrap().push(q);
                } else if !out.last().unwrap().is_empty() {
                    out.push(vec![]);
                }
            }
            out.retain(|v| !v.is_empty());
            out
        };
        let ann = match s.style {
            Style::Solid | Style::Dashed | Style::Dotted => {
                let mut last = None;
                for piece in pieces(pts) {
                    last = Some(match s.style {
                        Style::Solid => ch
                            .draw_series(LineSeries::new(piece, st))
                            .map_err(|x| e(&x))?,
                        Style::Dashed => ch
                            .draw_series(DashedLineSeries::new(piece, 9, 6, st))
                            .map_err(|x| e(&x))?,
                        _ => ch
                            .draw_series(DashedLineSeries::new(piece, 2, 5, st))
                            .map_err(|x| e(&x))?,
                    });
                }
                match last {
                    Some(a) => a,
                    None => continue,
                }
            }
            Style::Open(r) => ch
                .draw_series(
                    pts.into_iter()
                        .filter(inside)
                        .map(|q| Circle::new(q, r, col.stroke_width(1))),
                )
                .map_err(|x| e(&x))?,
            Style::Filled(r) => ch
                .draw_series(
                    pts.into_iter()
                        .filter(inside)
                        .map(|q| Circle::new(q, r, col.filled())),
                )
                .map_err(|x| e(&x))?,
            Style::Cross(r) => ch
                .draw_series(
                    pts.into_iter()
                        .filter(inside)
                        .map(|q| Cross::new(q, r, col.stroke_width(2))),
                )
                .map_err(|x| e(&x))?,
            Style::Cell(w, h) => ch
                .draw_series(pts.into_iter().filter(inside).map(|q| {
                    let a = ((q.0 - 0.5 * w).max(x0), (q.1 - 0.5 * h).max(y0));
                    let b = ((q.0 + 0.5 * w).min(x1), (q.1 + 0.5 * h).min(y1));
                    Rectangle::new([a, b], col.filled())
                }))
                .map_err(|x| e(&x))?,
        };
        if let Some(l) = &s.label {
            if labelled.insert(l.clone()) {
                labels.push(l.clone());
                let style = s.style;
                ann.label(l)
                    .legend(move |q| legend_marker::<DB>(style, col, q));
            }
        }
    }
    for &(a, b, c) in &p.arrows {
        let col = rgb(c);
        ch.draw_series(std::iter::once(PathElement::new(
            vec![a, b],
            col.stroke_width(2),
        )))
        .map_err(|x| e(&x))?;
        // Arrow head in pixel space.
        // backend_coord is absolute; the panel's area draws relative to its own origin.
        let base = area.get_base_pixel();
        let rel = |q: (i32, i32)| (q.0 - base.0, q.1 - base.1);
        let (pa, pb) = (rel(ch.backend_coord(&a)), rel(ch.backend_coord(&b)));
        let (dx, dy) = ((pb.0 - pa.0) as f64, (pb.1 - pa.1) as f64);
        let n = (dx * dx + dy * dy).sqrt().max(1e-9);
        let (ux, uy) = (dx / n, dy / n);
        let l = 11.0;
        let h1 = (
            pb.0 - (l * (ux * 0.94 - uy * 0.34)) as i32,
            pb.1 - (l * (uy * 0.94 + ux * 0.34)) as i32,
        );
        let h2 = (
            pb.0 - (l * (ux * 0.94 + uy * 0.34)) as i32,
            pb.1 - (l * (uy * 0.94 - ux * 0.34)) as i32,
        );
        area.draw(&Polygon::new(vec![pb, h1, h2], col.filled()))
            .map_err(|x| e(&x))?;
    }
    if let (false, Some(pos)) = (labelled.is_empty(), p.legend) {
        let font = ("sans-serif", 13).into_font();
        let area_px = ch.plotting_area().dim_in_pixel();
        let pos = legend_place(pos, &labels, &drawn, area_px, &font)?;
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font)
            .position(pos)
            .draw()
            .map_err(|x| e(&x))?;
    }
    for (i, t) in p.notes.iter().enumerate() {
        area.draw(&Text::new(
            t.clone(),
            (80, 45 + 18 * i as i32),
            ("sans-serif", 15),
        ))
        .map_err(|x| e(&x))?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &Figure,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: &dyn std::fmt::Display| x.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (head, body) = root.split_vertically(HEADER);
    // The parameter line; where it is wider than the figure (a coupled model's eight parameters
    // over one panel), on two lines, broken after a comma.
    let font = TextStyle::from(("sans-serif", 17).into_font());
    let room = head.dim_in_pixel().0 as i64 - 30;
    let fits = |s: &str| {
        head.estimate_text_size(s, &font)
            .map_or(true, |(w, _)| i64::from(w) <= room)
    };
    let params = if fits(&f.params) || !f.params.contains(", ") {
        vec![f.params.clone()]
    } else {
        let mut first = String::new();
        let mut items = f.params.split(", ").peekable();
        while let Some(&item) = items.peek() {
            let longer = if first.is_empty() {
                item.to_string()
            } else {
                format!("{first}, {item}")
            };
            if !first.is_empty() && !fits(&longer) {
                break;
            }
            first = longer;
            items.next();
        }
        let rest: Vec<&str> = items.collect();
        vec![format!("{first},"), rest.join(", ")]
    };
    let title_y = if params.len() > 1 { 4 } else { 8 };
    head.draw(&Text::new(
        f.title.clone(),
        (15, title_y),
        ("sans-serif", 24),
    ))
    .map_err(|x| e(&x))?;
    let first_y = if params.len() > 1 { 32 } else { 40 };
    for (i, line) in params.iter().enumerate() {
        head.draw(&Text::new(
            line.clone(),
            (15, first_y + 18 * i as i32),
            font.clone(),
        ))
        .map_err(|x| e(&x))?;
    }
    let rows = f.panels.len().div_ceil(f.cols);
    let areas = body.split_evenly((rows, f.cols));
    for (a, p) in areas.iter().zip(&f.panels) {
        draw_panel(a, p)?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Writes the figure as `stem.png` and `stem.svg`.
pub fn render(f: &Figure, stem: &Path) -> Result<()> {
    let size = f.size();
    let fail = |m: String| Error::Io {
        path: stem.display().to_string(),
        source: std::io::Error::other(m),
    };
    // PNG: drawn into memory, encoded as plotters would, written atomically.
    let png = stem.with_extension("png");
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw(
        BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
        f,
    )
    .map_err(fail)?;
    let mut file = crate::output::AtomicFile::create(&png)?;
    {
        use image::ImageEncoder;
        let mut w = std::io::BufWriter::new(file.writer());
        image::codecs::png::PngEncoder::new(&mut w)
            .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
            .map_err(|e| fail(e.to_string()))?;
        std::io::Write::flush(&mut w).map_err(|e| Error::Io {
            path: png.display().to_string(),
            source: e,
        })?;
    }
    file.commit()?;
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, size).into_drawing_area(),
        f,
    )
    .map_err(fail)?;
    let svg_path = stem.with_extension("svg");
    let mut file = crate::output::AtomicFile::create(&svg_path)?;
    use std::io::Write;
    file.writer()
        .write_all(svg.as_bytes())
        .map_err(|e| Error::Io {
            path: svg_path.display().to_string(),
            source: e,
        })?;
    file.commit()
}

/// Width and height from a PNG file's IHDR chunk.
pub fn png_size(path: &Path) -> Option<(u32, u32)> {
    let b = std::fs::read(path).ok()?;
    if b.len() < 24 || &b[1..4] != b"PNG" {
        return None;
    }
    let w = u32::from_be_bytes(b[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(b[20..24].try_into().ok()?);
    Some((w, h))
}

#[cfg(test)]
mod tests {
    use super::{best_legend, legend_box, tick_label, Legend, BEST_ORDER};
    use plotters::coord::ranged1d::ValueFormatter;
    use plotters::coord::types::RangedCoordf64;

    /// `Legend::Best` takes the first free place in its order, and the least covered one where
    /// none is free.
    #[test]
    fn the_best_legend_place_covers_the_fewest_points() {
        let (dim, area) = ((200, 80), (600, 400));
        // One point inside a place's box: the first other place.
        for &pos in &BEST_ORDER {
            let (l, t, r, b) = legend_box(pos, dim, area);
            assert!(
                l >= 5 && t >= 5 && r <= area.0 - 5 && b <= area.1 - 5,
                "{pos:?}"
            );
            let want = if pos == Legend::UpperLeft {
                Legend::UpperRight
            } else {
                Legend::UpperLeft
            };
            assert_eq!(
                best_legend(&[((l + r) / 2, (t + b) / 2)], dim, area, 4),
                want
            );
        }
        // A point just outside the pad is not covered, one within it is.
        let ul = legend_box(Legend::UpperLeft, dim, area);
        assert_eq!(
            best_legend(&[(ul.2 + 5, ul.1)], dim, area, 4),
            Legend::UpperLeft
        );
        assert_eq!(
            best_legend(&[(ul.2 + 3, ul.1)], dim, area, 4),
            Legend::UpperRight
        );
        // The upper corners taken, the upper middle is free.
        let ur = legend_box(Legend::UpperRight, dim, area);
        let pts = [(10, 10), (ur.2 - 10, ur.1 + 10)];
        assert_eq!(best_legend(&pts, dim, area, 4), Legend::UpperMiddle);
        // Every place covered: the one with the fewest points (two in the lower middle).
        let mut pts = Vec::new();
        for (k, &pos) in BEST_ORDER.iter().enumerate() {
            let (l, t, _, _) = legend_box(pos, dim, area);
            let n = if pos == Legend::LowerMiddle { 2 } else { 3 + k };
            pts.extend((0..n as i32).map(|i| (l + 10 + i, t + 10)));
        }
        assert_eq!(best_legend(&pts, dim, area, 4), Legend::LowerMiddle);
    }

    /// A zero tick reads "0.0" whatever its sign or rounding dust; others as plotters writes them.
    #[test]
    fn a_zero_tick_has_no_sign() {
        for z in [-0.0, -1e-17, -4e-7] {
            assert!(RangedCoordf64::format(&z).starts_with("-0"), "{z}");
            assert_eq!(tick_label(&z), RangedCoordf64::format(&z.abs()), "{z}");
        }
        for v in [-0.5, -1.0, -15.0, 0.0, 2.5, -0.00002] {
            assert_eq!(tick_label(&v), RangedCoordf64::format(&v), "{v}");
        }
    }
}
