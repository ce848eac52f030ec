//! PNG snapshots of the particles, for a quick look without ParaView.

use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{norm, FrameDefect, OutputError, ParticleFrame, Result, StyleDefect};

/// How [`render_particles`] draws a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PictureStyle {
    /// Width of the whole image \[px\]; the height follows from the aspect ratio of `bounds`.
    pub width_px: u32,
    /// Region shown, in metres: (x range, y range).
    pub bounds: ([f64; 2], [f64; 2]),
    /// Caption above the plot, e.g. "t = 0.156 s".
    pub title: String,
    /// Speed at the top of the colour scale \[m/s\]; `None` takes the fastest fluid particle.
    /// Fix it for a series of pictures so colours compare between frames.
    pub max_speed: Option<f64>,
}

// Layout in pixels. The plot gets whatever width is left, and its height is that width
// times the aspect ratio of the bounds, so one metre is the same number of pixels on both
// axes.
const TITLE_HEIGHT: u32 = 40;
const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 70;
const BAR_AREA_WIDTH: u32 = 120;
const BAR_WIDTH: u32 = 22;
/// Below this the colour bar has no room for its labels; shorter plots are padded.
const MIN_PLOT_HEIGHT: u32 = 160;
/// Narrowest plot that still shows something useful.
const MIN_PLOT_WIDTH: u32 = 100;
/// Guards against bounds like 1 m × 1 km turning into a gigapixel image.
const MAX_HEIGHT: u32 = 16_384;

pub(crate) const FONT: &str = "sans-serif";
const TITLE_FONT_SIZE: u32 = 24;
const DESC_FONT_SIZE: u32 = 18;
const TICK_FONT_SIZE: u32 = 15;
const BOUNDARY_GREY: RGBColor = RGBColor(150, 150, 150);
/// Free-surface particles: a red that viridis (purple–teal–yellow) never reaches.
const SURFACE_RED: RGBColor = RGBColor(220, 30, 40);

/// Disc radius per nearest-neighbour distance. Discs on a square lattice of spacing d
/// close the gaps once r ≥ d/√2 ≈ 0.71 d, but in a disordered (running) fluid the median
/// nearest neighbour sits closer than the mean spacing, so 0.71 leaves white specks; at
/// 0.95 a jittered block renders solid and its surface grows by under half a spacing.
const RADIUS_PER_SPACING: f64 = 0.95;

/// PNG picture of the particles in the x–y plane (in 3-D: projected onto x–y, y
/// vertical), fluid coloured by speed with the viridis colour map and a labelled colour
/// bar, boundary particles in grey, equal aspect ratio (metres), axes labelled `x [m]`,
/// `y [m]`, title given by the caller. When the frame has a `surface` scalar, fluid
/// particles where it is nonzero (the free surface) are drawn in red instead.
///
/// Particles are drawn as filled discs whose radius follows the particle spacing, which
/// is estimated from the median distance to the nearest neighbour in the projection, so
/// a fluid body looks continuous at any resolution and image size. Boundary particles
/// are drawn first so the fluid lies on top; particles with non-finite positions are
/// skipped, and a non-finite speed is drawn in the top colour.
///
/// # Errors
/// [`OutputError::InvalidFrame`] if the frame fails [`ParticleFrame::check`] or
/// `is_boundary` has the wrong length, [`OutputError::InvalidStyle`] for a style that
/// cannot be drawn, [`OutputError::Plot`] if drawing or saving fails (including an
/// unwritable path or an extension other than `.png`).
pub fn render_particles(
    path: &Path,
    frame: &ParticleFrame,
    is_boundary: &[bool],
    style: &PictureStyle,
) -> Result<()> {
    render_panels(
        path,
        &[Panel {
            frame,
            is_boundary,
            style: style.clone(),
            overlays: Vec::new(),
        }],
        1,
    )
}

/// Points or lines drawn over the particles of a [`Panel`], in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlay {
    /// The points; a line joins consecutive points.
    pub points: Vec<[f64; 2]>,
    /// Draw a line through the points (`true`) or a ring at each (`false`).
    pub line: bool,
    /// Colour, RGB.
    pub colour: [u8; 3],
}

/// One picture of a grid drawn by [`render_panels`].
#[derive(Clone, Debug)]
pub struct Panel<'a> {
    /// The particles.
    pub frame: &'a ParticleFrame,
    /// Which particles are boundary particles.
    pub is_boundary: &'a [bool],
    /// Title, bounds, colour scale.
    pub style: PictureStyle,
    /// Drawn over the particles, in order.
    pub overlays: Vec<Overlay>,
}

/// One PNG of several [`render_particles`] pictures on a grid of `columns` columns,
/// filled row by row, each with its own title, colour bar and overlays. Every panel
/// gets the size of the largest.
///
/// # Errors
/// As [`render_particles`], for any panel; [`OutputError::InvalidStyle`] also for no
/// panels or no columns.
pub fn render_panels(path: &Path, panels: &[Panel<'_>], columns: usize) -> Result<()> {
    let invalid_style = |reason| OutputError::InvalidStyle {
        path: path.to_path_buf(),
        reason,
    };
    if panels.is_empty() || columns == 0 {
        return Err(invalid_style(StyleDefect::NoPanels));
    }
    let mut layouts = Vec::with_capacity(panels.len());
    for panel in panels {
        let invalid_frame = |defect| OutputError::InvalidFrame {
            path: path.to_path_buf(),
            defect,
        };
        panel.frame.check().map_err(invalid_frame)?;
        if panel.is_boundary.len() != panel.frame.len() {
            return Err(invalid_frame(FrameDefect::MaskLength {
                expected: panel.frame.len(),
                got: panel.is_boundary.len(),
            }));
        }
        layouts.push(Layout::new(&panel.style).map_err(invalid_style)?);
    }
    register_fonts(path)?;
    let columns = columns.min(panels.len());
    let rows = panels.len().div_ceil(columns);
    let cell = (
        layouts.iter().map(|l| l.width).max().unwrap_or(1),
        layouts.iter().map(|l| l.height).max().unwrap_or(1),
    );
    let size = (cell.0 * columns as u32, cell.1 * rows as u32);
    if size.1 > MAX_HEIGHT * 2 {
        return Err(invalid_style(StyleDefect::TooTall {
            height: u64::from(size.1),
            max: MAX_HEIGHT * 2,
        }));
    }
    let plot_error = |message| OutputError::Plot {
        path: path.to_path_buf(),
        message,
    };
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(e.to_string()))?;
    for (k, (panel, layout)) in panels.iter().zip(&layouts).enumerate() {
        let (row, col) = ((k / columns) as u32, (k % columns) as u32);
        let area = root
            .clone()
            .shrink((col * cell.0, row * cell.1), (layout.width, layout.height));
        let max_speed = match panel.style.max_speed {
            Some(v) => v,
            None => fastest_fluid(panel.frame, panel.is_boundary),
        };
        draw(&area, panel, layout, max_speed).map_err(plot_error)?;
    }
    root.present().map_err(|e| plot_error(e.to_string()))
}

/// Sizes of the image and its parts, fixed before anything is drawn.
#[derive(Debug, PartialEq)]
struct Layout {
    width: u32,
    height: u32,
    /// Extra space above and below a plot shorter than [`MIN_PLOT_HEIGHT`].
    pad_top: u32,
    pad_bottom: u32,
}

impl Layout {
    fn new(style: &PictureStyle) -> std::result::Result<Self, StyleDefect> {
        let min_width = BAR_AREA_WIDTH + Y_LABEL_AREA + 2 * MARGIN + MIN_PLOT_WIDTH;
        if style.width_px < min_width {
            return Err(StyleDefect::TooNarrow {
                got: style.width_px,
                min: min_width,
            });
        }
        let ([x0, x1], [y0, y1]) = style.bounds;
        for (axis, lo, hi) in [("x", x0, x1), ("y", y0, y1)] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(StyleDefect::BadBounds { axis, lo, hi });
            }
        }
        if let Some(v) = style.max_speed {
            if !(v.is_finite() && v > 0.0) {
                return Err(StyleDefect::BadMaxSpeed(v));
            }
        }
        let plot_width = style.width_px - min_width + MIN_PLOT_WIDTH;
        let plot_height = (f64::from(plot_width) * (y1 - y0) / (x1 - x0)).round();
        let chrome = TITLE_HEIGHT + 2 * MARGIN + X_LABEL_AREA;
        let too_tall = f64::from(MAX_HEIGHT - chrome);
        if plot_height > too_tall {
            return Err(StyleDefect::TooTall {
                height: plot_height as u64 + u64::from(chrome),
                max: MAX_HEIGHT,
            });
        }
        // Checked against the limit just above, so the cast keeps the value.
        let plot_height = (plot_height as u32).max(1);
        let pad = MIN_PLOT_HEIGHT.saturating_sub(plot_height);
        Ok(Self {
            width: style.width_px,
            height: chrome + plot_height + pad,
            pad_top: pad / 2,
            pad_bottom: pad - pad / 2,
        })
    }
}

/// plotters' font table is global; the machines have no system fonts, so the embedded
/// DejaVu Sans is registered once under the family name every text style here uses.
pub(crate) fn register_fonts(path: &Path) -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(OutputError::Plot {
            path: path.to_path_buf(),
            message: "the embedded DejaVu Sans font was rejected by plotters".into(),
        })
    }
}

/// Top of the colour scale when the caller gives none: the fastest fluid particle, or
/// 1 m/s for a fluid at rest so the bar still has a range.
fn fastest_fluid(frame: &ParticleFrame, is_boundary: &[bool]) -> f64 {
    let fastest = frame
        .velocities
        .iter()
        .zip(is_boundary)
        .filter(|(_, boundary)| !**boundary)
        .map(|(v, _)| norm(*v))
        .filter(|s| s.is_finite())
        .fold(0.0, f64::max);
    if fastest > 0.0 {
        fastest
    } else {
        1.0
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panel: &Panel<'_>,
    layout: &Layout,
    max_speed: f64,
) -> std::result::Result<(), String> {
    let style = &panel.style;
    let ([x0, x1], [y0, y1]) = style.bounds;
    let (title_area, body) = root.split_vertically(TITLE_HEIGHT);
    title_area
        .draw_text(
            &style.title,
            &TextStyle::from((FONT, TITLE_FONT_SIZE).into_font())
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
            (layout.width as i32 / 2, TITLE_HEIGHT as i32 / 2 + 4),
        )
        .map_err(|e| e.to_string())?;
    let (plot_side, bar_side) = body.split_horizontally(layout.width - BAR_AREA_WIDTH);

    let mut chart = ChartBuilder::on(&plot_side)
        .margin_top(MARGIN + layout.pad_top)
        .margin_bottom(MARGIN + layout.pad_bottom)
        .margin_left(MARGIN)
        .margin_right(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .axis_desc_style((FONT, DESC_FONT_SIZE))
        .label_style((FONT, TICK_FONT_SIZE))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()
        .map_err(|e| e.to_string())?;

    let plot = chart.plotting_area().strip_coord_spec();
    draw_particles(&plot, panel.frame, panel.is_boundary, style, max_speed)?;
    draw_overlays(&plot, &panel.overlays, style)?;

    draw_colour_bar(&bar_side, layout, max_speed)
}

fn draw_overlays<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    overlays: &[Overlay],
    style: &PictureStyle,
) -> std::result::Result<(), String> {
    let ([x0, x1], [y0, y1]) = style.bounds;
    let (w, h) = plot.dim_in_pixel();
    // Far-off points saturate instead of wrapping.
    let to_pixel = |p: &[f64; 2]| {
        (
            ((p[0] - x0) / (x1 - x0) * f64::from(w)).round() as i32,
            (f64::from(h) - (p[1] - y0) / (y1 - y0) * f64::from(h)).round() as i32,
        )
    };
    for overlay in overlays {
        let [r, g, b] = overlay.colour;
        let colour = RGBColor(r, g, b);
        let pixels: Vec<(i32, i32)> = overlay
            .points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(to_pixel)
            .collect();
        if overlay.line {
            plot.draw(&PathElement::new(pixels, colour.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        } else {
            for p in pixels {
                plot.draw(&Circle::new(p, 4, colour.stroke_width(2)))
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    Ok(())
}

fn draw_particles<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    frame: &ParticleFrame,
    is_boundary: &[bool],
    style: &PictureStyle,
    max_speed: f64,
) -> std::result::Result<(), String> {
    let ([x0, x1], [y0, y1]) = style.bounds;
    let (w, h) = plot.dim_in_pixel();
    let px_per_m = f64::from(w) / (x1 - x0);
    let to_pixel = |p: &[f64; 3]| {
        (
            (p[0] - x0) * px_per_m,
            f64::from(h) - (p[1] - y0) * f64::from(h) / (y1 - y0),
        )
    };
    // Only what is in view sets the disc size, so a particle that has flown far off does
    // not stretch the neighbour grid.
    let in_view: Vec<[f64; 2]> = frame
        .positions
        .iter()
        .filter(|p| (x0..=x1).contains(&p[0]) && (y0..=y1).contains(&p[1]))
        .map(|p| [p[0], p[1]])
        .collect();
    let radius = spacing(&in_view).map_or(2.0, |d| RADIUS_PER_SPACING * d * px_per_m);
    // A disc must cover at least the pixel its centre lies in (no pixel centre is farther
    // than √2/2 from a point of its pixel); a cap keeps one lone particle from covering
    // the picture.
    let radius = radius.clamp(std::f64::consts::FRAC_1_SQRT_2, 0.05 * f64::from(w));

    let colour_map = ViridisRGB;
    let surface = frame.scalar("surface");
    for boundary_pass in [true, false] {
        for (i, ((p, v), &boundary)) in frame
            .positions
            .iter()
            .zip(&frame.velocities)
            .zip(is_boundary)
            .enumerate()
        {
            if boundary != boundary_pass || !(p[0].is_finite() && p[1].is_finite()) {
                continue;
            }
            let colour = if boundary {
                BOUNDARY_GREY
            } else if surface.is_some_and(|s| s[i] != 0.0) {
                SURFACE_RED
            } else {
                let t = norm(*v) / max_speed;
                // NaN fails the comparison and lands at the top of the scale too.
                let t = if t <= 1.0 { t.max(0.0) } else { 1.0 };
                colour_map.get_color_normalized(t as f32, 0.0, 1.0)
            };
            let (cx, cy) = to_pixel(p);
            fill_disc(plot, (w, h), (cx, cy), radius, &colour)?;
        }
    }
    Ok(())
}

/// Fills the pixels whose centres lie within `r` of `(cx, cy)`, clipped to the plot so
/// particles at the edge do not paint over the axes.
fn fill_disc<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    (w, h): (u32, u32),
    (cx, cy): (f64, f64),
    r: f64,
    colour: &RGBColor,
) -> std::result::Result<(), String> {
    // Far-off particles give huge or infinite bounds; `as i32` saturates them, which
    // leaves the ranges empty instead of wrapping.
    let top = (cy - r - 0.5).ceil().max(0.0) as i32;
    let bottom = (cy + r - 0.5).floor().min(f64::from(h) - 1.0) as i32;
    for iy in top..=bottom {
        let dy = f64::from(iy) + 0.5 - cy;
        let half = (r * r - dy * dy).max(0.0).sqrt();
        let left = (cx - half - 0.5).ceil().max(0.0) as i32;
        let right = (cx + half - 0.5).floor().min(f64::from(w) - 1.0) as i32;
        for ix in left..=right {
            plot.draw_pixel((ix, iy), colour)
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Typical particle spacing in the x–y projection \[m\]: the median distance from each
/// point to its nearest neighbour.
///
/// Neighbours are searched in a grid whose cells hold a few points each. Its cell size
/// comes from the area the points occupy, not from their bounding box, because a dam
/// break fills a small part of its tank: a first, fine grid of cell size
/// c₀ = √(box area / N) counts the K cells that hold a point, the occupied area is then
/// about K c₀², and cells of twice the spacing that area implies put the nearest
/// neighbour of every point inside a body within the 3 × 3 cells around it. Points with
/// none there (spray) are left out of the median. Returns `None` when fewer than two
/// distinct points are given.
fn spacing(points: &[[f64; 2]]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let n = points.len() as f64;
    let longest = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    // Points on (or very near) one line have almost no area; then the spacing along the
    // line, longest / N, is the scale to look at.
    let line_cell = longest / n;
    if !(line_cell > 0.0 && line_cell.is_finite()) {
        return None;
    }
    let key = |p: &[f64; 2], cell: f64| {
        (
            ((p[0] - lo[0]) / cell).floor() as i64,
            ((p[1] - lo[1]) / cell).floor() as i64,
        )
    };

    let fine = ((hi[0] - lo[0]) * (hi[1] - lo[1]) / n)
        .sqrt()
        .max(line_cell);
    let occupied: HashSet<(i64, i64)> = points.iter().map(|p| key(p, fine)).collect();
    let occupied_area = occupied.len() as f64 * fine * fine;
    let cell = (2.0 * (occupied_area / n).sqrt()).max(2.0 * line_cell);

    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::with_capacity(occupied.len());
    for (i, p) in points.iter().enumerate() {
        grid.entry(key(p, cell)).or_default().push(i);
    }
    let mut nearest = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let (kx, ky) = key(p, cell);
        let mut best = f64::INFINITY;
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(members) = grid.get(&(kx + dx, ky + dy)) else {
                    continue;
                };
                for &j in members {
                    let d2 = (points[j][0] - p[0]).powi(2) + (points[j][1] - p[1]).powi(2);
                    // Coincident points (3-D columns seen from above) say nothing of spacing.
                    if j != i && d2 > 0.0 {
                        best = best.min(d2);
                    }
                }
            }
        }
        if best <= cell * cell {
            nearest.push(best);
        }
    }
    if nearest.is_empty() {
        return Some(cell);
    }
    let mid = nearest.len() / 2;
    let (_, median, _) = nearest.select_nth_unstable_by(mid, f64::total_cmp);
    Some(median.sqrt())
}

fn draw_colour_bar<DB: DrawingBackend>(
    bar_side: &DrawingArea<DB, Shift>,
    layout: &Layout,
    max_speed: f64,
) -> std::result::Result<(), String> {
    let (area_width, _) = bar_side.dim_in_pixel();
    let mut bar = ChartBuilder::on(bar_side)
        .margin_top(MARGIN + layout.pad_top)
        .margin_bottom(MARGIN + layout.pad_bottom + X_LABEL_AREA)
        .margin_left(4)
        .margin_right(MARGIN)
        .right_y_label_area_size(area_width.saturating_sub(4 + MARGIN + BAR_WIDTH))
        .build_cartesian_2d(0.0..1.0, 0.0..max_speed)
        .map_err(|e| e.to_string())?;
    bar.configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(6)
        .set_tick_mark_size(LabelAreaPosition::Right, 6)
        .y_desc("speed [m/s]")
        .axis_desc_style((FONT, DESC_FONT_SIZE))
        .label_style((FONT, TICK_FONT_SIZE))
        .draw()
        .map_err(|e| e.to_string())?;

    let strip = bar.plotting_area().strip_coord_spec();
    let (w, h) = strip.dim_in_pixel();
    let colour_map = ViridisRGB;
    for row in 0..h {
        // Row 0 is the top of the bar, i.e. the top of the scale.
        let t = 1.0 - (f64::from(row) + 0.5) / f64::from(h);
        let colour = colour_map.get_color_normalized(t as f32, 0.0, 1.0);
        strip
            .draw(&Rectangle::new(
                [(0, row as i32), (w as i32, row as i32 + 1)],
                colour.filled(),
            ))
            .map_err(|e| e.to_string())?;
    }
    strip
        .draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{lattice, temp_dir, unwritable_path};
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    fn png_size(bytes: &[u8]) -> (u32, u32) {
        let be =
            |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        (be(16), be(20))
    }

    /// The 100 × 40 lattice of the visual check, with a wall row below and columns beside.
    fn tank_frame() -> (ParticleFrame, Vec<bool>) {
        let dx = 0.01;
        let mut frame = lattice(100, 40, dx);
        let mut boundary = vec![false; frame.len()];
        let mut add_wall = |x: f64, y: f64| {
            frame.positions.push([x, y, 0.0]);
            frame.velocities.push([0.0; 3]);
            for (_, values) in &mut frame.scalars {
                values.push(0.0);
            }
            boundary.push(true);
        };
        for i in -3..103 {
            for layer in 1..=3 {
                add_wall((f64::from(i) + 0.5) * dx, (0.5 - f64::from(layer)) * dx);
            }
        }
        for j in 0..60 {
            for layer in 1..=3 {
                let y = (f64::from(j) + 0.5) * dx;
                add_wall((0.5 - f64::from(layer)) * dx, y);
                add_wall((99.5 + f64::from(layer)) * dx, y);
            }
        }
        (frame, boundary)
    }

    fn tank_style() -> PictureStyle {
        PictureStyle {
            width_px: 1000,
            bounds: ([-0.05, 1.05], [-0.05, 0.65]),
            title: "t = 0.125 s".into(),
            max_speed: None,
        }
    }

    #[test]
    fn png_is_written_with_the_aspect_ratio_of_the_bounds() {
        let dir = temp_dir("png");
        let path = dir.join("lattice.png");
        let (frame, boundary) = tank_frame();
        let style = tank_style();
        render_particles(&path, &frame, &boundary, &style).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes[..8], PNG_SIGNATURE);

        let layout = Layout::new(&style).unwrap();
        assert_eq!(png_size(&bytes), (layout.width, layout.height));
        let plot_width = f64::from(1000 - BAR_AREA_WIDTH - Y_LABEL_AREA - 2 * MARGIN);
        let plot_height = f64::from(layout.height - TITLE_HEIGHT - 2 * MARGIN - X_LABEL_AREA);
        assert!((plot_height / plot_width - 0.7 / 1.1).abs() < 2.0 / plot_width);

        // Whether text and colours really render can only be judged by eye: set
        // SPHLAB_PICTURE_OUT=file.png to keep a copy of the picture.
        if let Some(copy) = std::env::var_os("SPHLAB_PICTURE_OUT") {
            std::fs::copy(&path, copy).unwrap();
        }
    }

    #[test]
    fn panels_tile_the_image_and_overlays_are_drawn() {
        let dir = temp_dir("panels");
        let (frame, boundary) = tank_frame();
        let style = tank_style();
        let layout = Layout::new(&style).unwrap();
        let panel = |overlays: Vec<Overlay>| Panel {
            frame: &frame,
            is_boundary: &boundary,
            style: style.clone(),
            overlays,
        };
        // Three panels on two columns: two rows.
        let path = dir.join("grid.png");
        render_panels(
            &path,
            &[panel(Vec::new()), panel(Vec::new()), panel(Vec::new())],
            2,
        )
        .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(png_size(&bytes), (2 * layout.width, 2 * layout.height));
        // An overlay changes the picture; one far off the bounds does not.
        let plain = dir.join("plain.png");
        render_panels(&plain, &[panel(Vec::new())], 1).unwrap();
        let line = |points: Vec<[f64; 2]>| Overlay {
            points,
            line: true,
            colour: [255, 0, 0],
        };
        let drawn = dir.join("drawn.png");
        render_panels(
            &drawn,
            &[panel(vec![line(vec![[0.0, 0.6], [1.0, 0.6]])])],
            1,
        )
        .unwrap();
        let off = dir.join("off.png");
        render_panels(&off, &[panel(vec![line(vec![[5.0, 5.0], [6.0, 5.0]])])], 1).unwrap();
        let read = |p: &Path| std::fs::read(p).unwrap();
        assert_ne!(read(&plain), read(&drawn));
        assert_eq!(read(&plain), read(&off));
        assert!(matches!(
            render_panels(&dir.join("none.png"), &[], 2),
            Err(OutputError::InvalidStyle {
                reason: StyleDefect::NoPanels,
                ..
            })
        ));
    }

    /// A dam-break-like frame: a jittered fluid block of `n_fluid` particles, 0.6 m × 0.3 m,
    /// moving in a 1.5 m tank, plus three layers of wall particles.
    fn dam_break(n_fluid: usize) -> (ParticleFrame, Vec<bool>) {
        let dx = (0.6 * 0.3 / n_fluid as f64).sqrt();
        let (nx, ny) = ((0.6 / dx).round() as usize, (0.3 / dx).round() as usize);
        let mut frame = lattice(nx, ny, dx);
        // A fixed linear congruential sequence: disorder like a running simulation,
        // without a random-number crate, identical on every run.
        let mut state = 12345_u64;
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * dx
        };
        for (p, v) in frame.positions.iter_mut().zip(&mut frame.velocities) {
            p[0] += jitter();
            p[1] += jitter();
            *v = [2.0 * p[0] * (0.3 - p[1]), -p[1], 0.0];
        }
        let mut boundary = vec![false; frame.len()];
        let nx_wall = (1.5 / dx).round() as i64;
        let ny_wall = (0.6 / dx).round() as i64;
        let mut wall = |x: f64, y: f64| {
            frame.positions.push([x, y, 0.0]);
            frame.velocities.push([0.0; 3]);
            for (_, values) in &mut frame.scalars {
                values.push(0.0);
            }
            boundary.push(true);
        };
        for layer in 1..=3 {
            let offset = (0.5 - f64::from(layer)) * dx;
            for i in -3..nx_wall + 3 {
                wall((i as f64 + 0.5) * dx, offset);
            }
            for j in 0..ny_wall {
                wall(offset, (j as f64 + 0.5) * dx);
                wall(1.5 - offset, (j as f64 + 0.5) * dx);
            }
        }
        (frame, boundary)
    }

    #[test]
    fn dam_break_picture_renders_fast() {
        // Guards against a quadratic neighbour search or per-point allocations creeping
        // into the renderer: 20 000 points take a few ms optimised; the bound is loose so
        // a slow or busy machine does not fail it.
        let dir = temp_dir("png-dam");
        let path = dir.join("dam.png");
        let (frame, boundary) = dam_break(20_000);
        let style = PictureStyle {
            width_px: 1200,
            bounds: ([-0.05, 1.55], [-0.05, 0.65]),
            title: "t = 0.156 s".into(),
            max_speed: Some(1.5),
        };
        let start = std::time::Instant::now();
        render_particles(&path, &frame, &boundary, &style).unwrap();
        let elapsed = start.elapsed();
        assert!(elapsed.as_secs_f64() < 2.0, "{elapsed:?}");
        eprintln!("rendered {} particles in {elapsed:?}", frame.len());

        // SPHLAB_DAM_OUT=file.png keeps a 10 000-particle dam break for a look by eye.
        if let Some(copy) = std::env::var_os("SPHLAB_DAM_OUT") {
            let (frame, boundary) = dam_break(10_000);
            render_particles(Path::new(&copy), &frame, &boundary, &style).unwrap();
        }
    }

    #[test]
    fn spacing_of_a_lattice_is_its_pitch() {
        let projected = |frame: &ParticleFrame| -> Vec<[f64; 2]> {
            frame.positions.iter().map(|p| [p[0], p[1]]).collect()
        };
        let block = projected(&lattice(30, 20, 0.02));
        let d = spacing(&block).unwrap();
        assert!((d - 0.02).abs() < 1e-12, "{d}");

        // A block filling a corner of a much larger box, with one far particle: the
        // dam-break situation the occupied-area estimate exists for.
        let mut sparse = projected(&lattice(40, 40, 0.005));
        sparse.push([1.5, 0.6]);
        let d = spacing(&sparse).unwrap();
        assert!((d - 0.005).abs() < 1e-12, "{d}");

        let line: Vec<[f64; 2]> = (0..50).map(|i| [0.1 * f64::from(i), 1.0]).collect();
        let d = spacing(&line).unwrap();
        assert!((d - 0.1).abs() < 1e-9, "{d}");

        assert_eq!(spacing(&[[0.0; 2]]), None);
        assert_eq!(spacing(&[[1.0, 2.0], [1.0, 2.0]]), None);
    }

    #[test]
    fn short_plots_are_padded_to_fit_the_colour_bar() {
        let style = PictureStyle {
            bounds: ([0.0, 10.0], [0.0, 0.1]),
            ..tank_style()
        };
        let layout = Layout::new(&style).unwrap();
        assert_eq!(
            layout.height,
            TITLE_HEIGHT + 2 * MARGIN + X_LABEL_AREA + MIN_PLOT_HEIGHT
        );
        assert!(layout.pad_top > 0 && layout.pad_bottom > 0);
    }

    #[test]
    fn bad_styles_and_masks_are_errors() {
        let dir = temp_dir("png-bad");
        let path = dir.join("bad.png");
        let (frame, boundary) = tank_frame();
        let cases = [
            PictureStyle {
                width_px: 10,
                ..tank_style()
            },
            PictureStyle {
                bounds: ([1.0, 1.0], [0.0, 1.0]),
                ..tank_style()
            },
            PictureStyle {
                bounds: ([0.0, 1.0], [0.0, f64::NAN]),
                ..tank_style()
            },
            PictureStyle {
                bounds: ([0.0, 0.001], [0.0, 1000.0]),
                ..tank_style()
            },
            PictureStyle {
                max_speed: Some(0.0),
                ..tank_style()
            },
        ];
        for style in &cases {
            let err = render_particles(&path, &frame, &boundary, style).unwrap_err();
            assert!(matches!(err, OutputError::InvalidStyle { .. }), "{err}");
        }
        let err = render_particles(&path, &frame, &boundary[1..], &tank_style()).unwrap_err();
        assert!(matches!(
            err,
            OutputError::InvalidFrame {
                defect: FrameDefect::MaskLength { .. },
                ..
            }
        ));
        assert!(!path.exists());
    }

    #[test]
    fn unwritable_path_is_named() {
        let dir = temp_dir("png-unwritable");
        let path = unwritable_path(&dir, "frame.png");
        let (frame, boundary) = tank_frame();
        let err = render_particles(&path, &frame, &boundary, &tank_style()).unwrap_err();
        assert!(matches!(err, OutputError::Plot { .. }), "{err}");
        assert!(
            err.to_string().contains(&path.display().to_string()),
            "{err}"
        );
    }

    #[test]
    fn projects_3d_and_survives_nan() {
        let dir = temp_dir("png-3d");
        let path = dir.join("cube.png");
        let mut frame = lattice(10, 10, 0.1);
        frame.dimension = 3;
        for p in &mut frame.positions {
            p[2] = 0.3;
        }
        frame.positions[0] = [f64::NAN, 0.0, 0.0];
        frame.velocities[1] = [f64::NAN; 3];
        let boundary = vec![false; frame.len()];
        let style = PictureStyle {
            width_px: 400,
            bounds: ([0.0, 1.0], [0.0, 1.0]),
            title: "3-D".into(),
            max_speed: Some(2.0),
        };
        render_particles(&path, &frame, &boundary, &style).unwrap();
        assert_eq!(std::fs::read(&path).unwrap()[..8], PNG_SIGNATURE);
    }
}
