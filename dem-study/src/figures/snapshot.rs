//! The snapshot figure: the configuration coloured by grain type, cut through by three
//! planes, and the section geometry it draws (which grains a plane cuts, and the
//! radius of each cross-section disc).

use dem_core::{Domain, Grains, Vec3, WallSide};
use dem_io::PlotError;
use dem_io::plot::{Drawn, FAMILY, TYPE_COLOURS, render, type_colour};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// The configuration coloured by grain type, the paper's snapshot figure, written to
/// `path` as a PNG of [`snapshot_size`]: three cuts through the packing, each grain
/// that a plane cuts drawn as its cross-section disc (radius `sqrt(R² − δ²)` at a
/// distance `δ` of its centre from the plane, periodic axes taken into account):
///
/// - a side view (x–z) cut by the plane `y = y_mid` through the middle of the box, with
///   the static bottom wall and the moving top wall;
/// - the bottom and top planes (x–y) at `z = z_bottom + c` and `z = z_top − c`, `c` the
///   smallest grain radius (so that every grain touching a wall is cut), see
///   [`snapshot_planes`].
///
/// The panels keep the box's aspect ratio and are laid out (in a row, stacked, or the
/// side view above the two planes) to draw the grains as large as the canvas allows;
/// the discs are clipped to their panel, periodic images included, and a legend maps
/// the colours to the grain types. Grains with a position or radius that is not
/// finite or a radius that is not positive are left out; no grain at all gives the
/// three empty panels. A box with an axis of zero or non-finite extent is
/// [`PlotError::InvalidInput`].
pub fn snapshot_figure(
    grains: &Grains,
    domain: &Domain,
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    let (lo, hi) = (domain.lo, domain.hi);
    for (axis, a, b) in [("x", lo.x, hi.x), ("y", lo.y, hi.y), ("z", lo.z, hi.z)] {
        if !(a.is_finite() && b.is_finite() && b > a && (b - a).is_finite()) {
            return Err(PlotError::InvalidInput {
                path: path.to_path_buf(),
                what: format!("a box whose {axis} extent [{a}, {b}] is empty or not finite"),
            });
        }
    }
    let layout = snapshot_layout(domain.lengths());
    let planes = snapshot_planes(grains, domain);
    let (z_bottom, z_top) = wall_heights(domain);
    let sections = [
        (
            section_discs(grains, domain, SectionAxis::Y, planes.side_y),
            format!("side view (x–z), cut at y = {:.2}", planes.side_y),
            ("x / d", "z / d"),
            SectionAxis::Y,
        ),
        (
            section_discs(grains, domain, SectionAxis::Z, planes.bottom_z),
            format!(
                "bottom plane (x–y), z = {:.2} ({:.2} above the wall)",
                planes.bottom_z,
                planes.bottom_z - z_bottom
            ),
            ("x / d", "y / d"),
            SectionAxis::Z,
        ),
        (
            section_discs(grains, domain, SectionAxis::Z, planes.top_z),
            format!(
                "top plane (x–y), z = {:.2} ({:.2} below the wall)",
                planes.top_z,
                z_top - planes.top_z
            ),
            ("x / d", "y / d"),
            SectionAxis::Z,
        ),
    ];
    // one legend entry per type: its diameter (that of its first grain)
    let mut types: Vec<(u32, f64)> = Vec::new();
    for i in drawable_grains(grains) {
        let t = grains.grain_type[i];
        if !types.iter().any(|&(s, _)| s == t) {
            types.push((t, 2.0 * grains.radius[i]));
        }
    }
    types.sort_by_key(|&(t, _)| t);
    let total = drawable_grains(grains).count();
    render(path, layout.size, |root| {
        root.fill(&WHITE)?;
        let centre = |size| {
            TextStyle::from((FAMILY, size).into_font())
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top))
        };
        let w = layout.size.0 as i32;
        root.draw_text(
            &format!("Grains coloured by type — {title}"),
            &centre(24),
            (w / 2, 8),
        )?;
        root.draw_text(
            &format!(
                "cuts through the packing ({total} grains): each grain cut by a panel's \
                 plane is drawn as its cross-section; bottom wall static, top wall moving +x"
            ),
            &centre(15),
            (w / 2, 38),
        )?;
        for ((discs, caption, labels, normal), rect) in sections.iter().zip(&layout.panels) {
            let (ua, va) = normal.in_plane();
            let walls = (*normal == SectionAxis::Y).then_some((z_bottom, z_top));
            section_panel(
                root,
                rect,
                &SectionPanel {
                    caption: &format!("{caption}: {} grains", discs.len()),
                    u: (lo[ua], hi[ua]),
                    v: (lo[va], hi[va]),
                    u_period: domain.periodic[ua].then_some(hi[ua] - lo[ua]),
                    v_period: domain.periodic[va].then_some(hi[va] - lo[va]),
                    labels: *labels,
                    walls,
                },
                discs,
            )?;
        }
        legend(root, &types, layout.size)
    })
}

/// The axis normal to a section plane of [`section_discs`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SectionAxis {
    /// A plane `x = const`, seen as (y, z).
    X,
    /// A plane `y = const`, seen as (x, z): the side view.
    Y,
    /// A plane `z = const`, seen as (x, y): the bottom and top planes.
    Z,
}

impl SectionAxis {
    /// The index of the axis (x = 0).
    pub fn index(self) -> usize {
        match self {
            SectionAxis::X => 0,
            SectionAxis::Y => 1,
            SectionAxis::Z => 2,
        }
    }

    /// The in-plane axes `(u, v)` of a section: (y, z), (x, z) or (x, y).
    pub fn in_plane(self) -> (usize, usize) {
        match self {
            SectionAxis::X => (1, 2),
            SectionAxis::Y => (0, 2),
            SectionAxis::Z => (0, 1),
        }
    }
}

/// A grain's cross-section by a plane (see [`section_discs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionDisc {
    /// Index of the grain in [`Grains`].
    pub index: usize,
    /// Centre along the first in-plane axis ([`SectionAxis::in_plane`]), wrapped into
    /// the box along a periodic axis.
    pub u: f64,
    /// Centre along the second in-plane axis, wrapped likewise.
    pub v: f64,
    /// Radius of the cross-section, `sqrt(R² − δ²)`.
    pub radius: f64,
    /// The grain's type.
    pub grain_type: u32,
}

/// The indices of the grains with a finite position, a finite positive radius and a
/// type (all per-grain columns present).
fn drawable_grains(grains: &Grains) -> impl Iterator<Item = usize> + '_ {
    let n = grains
        .len()
        .min(grains.position.len())
        .min(grains.radius.len())
        .min(grains.grain_type.len());
    (0..n).filter(|&i| {
        let r = grains.radius[i];
        grains.position[i].iter().all(|c| c.is_finite()) && r.is_finite() && r > 0.0
    })
}

/// The period of axis `k` of `domain` when it is periodic with a usable length.
fn period(domain: &Domain, k: usize) -> Option<f64> {
    let l = domain.hi[k] - domain.lo[k];
    (domain.periodic[k] && l.is_finite() && l > 0.0).then_some(l)
}

/// The grains cut by the plane normal to `normal` at coordinate `at`, each as its
/// cross-section disc: a grain of radius `R` whose centre lies at a distance `δ < R`
/// from the plane (the minimum image along a periodic axis) gives a disc of radius
/// `sqrt(R² − δ²)`; grains not cut (`δ ≥ R`) and grains that cannot be drawn (a
/// position or radius not finite, a radius not positive) are left out. The disc
/// centres are wrapped into the box along periodic in-plane axes.
pub fn section_discs(
    grains: &Grains,
    domain: &Domain,
    normal: SectionAxis,
    at: f64,
) -> Vec<SectionDisc> {
    if !at.is_finite() {
        return Vec::new();
    }
    let k = normal.index();
    let (ua, va) = normal.in_plane();
    let wrap = |c: f64, axis: usize| match period(domain, axis) {
        Some(l) => {
            let lo = domain.lo[axis];
            let w = c - l * ((c - lo) / l).floor();
            if w.is_finite() { w } else { c }
        }
        None => c,
    };
    drawable_grains(grains)
        .filter_map(|i| {
            let p = grains.position[i];
            let r = grains.radius[i];
            let mut d = p[k] - at;
            if let Some(l) = period(domain, k) {
                d -= l * (d / l).round();
            }
            let d = d.abs();
            (d < r).then(|| SectionDisc {
                index: i,
                u: wrap(p[ua], ua),
                v: wrap(p[va], va),
                radius: ((r - d) * (r + d)).sqrt(),
                grain_type: grains.grain_type[i],
            })
        })
        .collect()
}

/// The three planes of [`snapshot_figure`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapshotPlanes {
    /// The side view's plane `y = y_mid`, the middle of the box.
    pub side_y: f64,
    /// The bottom plane `z = z_bottom + c`.
    pub bottom_z: f64,
    /// The top plane `z = z_top − c`.
    pub top_z: f64,
}

/// The heights of the bottom and top walls (the box's z bounds where it has none).
fn wall_heights(domain: &Domain) -> (f64, f64) {
    let at = |side, default: f64| {
        domain
            .wall(side)
            .map(|w| w.z)
            .filter(|z| z.is_finite())
            .unwrap_or(default)
    };
    (
        at(WallSide::Bottom, domain.lo.z),
        at(WallSide::Top, domain.hi.z),
    )
}

/// The planes of [`snapshot_figure`]: `y_mid` the middle of the box along y, and the
/// planes at a distance `c` inside the bottom and top walls (the box's z bounds where
/// there is no wall), `c` the smallest radius of the grains (at most a quarter of the
/// wall gap; 0.5, the smallest grain's radius in the paper's units, when there are no
/// grains). A grain touching a wall is cut by its plane: a small grain through its
/// centre, a grain of radius `R` in a disc of radius `sqrt(2Rc − c²)`.
pub fn snapshot_planes(grains: &Grains, domain: &Domain) -> SnapshotPlanes {
    let (z_bottom, z_top) = wall_heights(domain);
    let smallest = drawable_grains(grains)
        .map(|i| grains.radius[i])
        .reduce(f64::min)
        .unwrap_or(0.5);
    let gap = z_top - z_bottom;
    let c = if gap.is_finite() && gap > 0.0 {
        smallest.min(0.25 * gap)
    } else {
        smallest
    };
    SnapshotPlanes {
        side_y: domain.lo.y + 0.5 * (domain.hi.y - domain.lo.y),
        bottom_z: z_bottom + c,
        top_z: z_top - c,
    }
}

/// Width of [`snapshot_figure`] and its largest height, in pixels; the height fits the
/// box ([`snapshot_size`]).
pub const SNAPSHOT_SIZE: (u32, u32) = (1600, 1200);

/// Smallest height of [`snapshot_figure`].
const SNAPSHOT_MIN_HEIGHT: u32 = 420;
/// Title and subtitle.
const TITLE_H: f64 = 62.0;
/// The legend strip at the bottom.
const LEGEND_H: f64 = 46.0;
/// Caption above a panel.
const CAPTION_H: f64 = 30.0;
/// Tick labels and axis description below a panel.
const AXIS_H: f64 = 52.0;
/// Tick labels and axis description left of a panel.
const AXIS_W: f64 = 62.0;
/// Space right of a panel.
const PAD_R: f64 = 26.0;
/// Left and right margins of the figure.
const OUTER: f64 = 10.0;

/// A panel's plotting area in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelRect {
    x: i32,
    y: i32,
    w: u32,
    h: u32,
}

/// Where [`snapshot_figure`] puts its panels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SnapshotLayout {
    size: (u32, u32),
    /// Side view, bottom plane, top plane.
    panels: [PixelRect; 3],
}

/// The size of the PNG that [`snapshot_figure`] writes for `domain`: [`SNAPSHOT_SIZE`]'s
/// width and a height between 420 pixels and its height, fitted to the box (`None`: a
/// box that cannot be drawn).
pub fn snapshot_size(domain: &Domain) -> Option<(u32, u32)> {
    let l = domain.lengths();
    l.iter()
        .all(|c| c.is_finite() && *c > 0.0)
        .then(|| snapshot_layout(l).size)
}

/// The layout of the three panels (side x–z, bottom x–y, top x–y) at one scale for
/// the box of edge lengths `l`: among a row of three, a column of three, and the side
/// view above the two planes, the one that draws the box largest.
fn snapshot_layout(l: Vec3) -> SnapshotLayout {
    let (width, max_height) = (f64::from(SNAPSHOT_SIZE.0), f64::from(SNAPSHOT_SIZE.1));
    // data extents of the panels
    let extents = [(l.x, l.z), (l.x, l.y), (l.x, l.y)];
    let arrangements: [&[&[usize]]; 3] = [&[&[0, 1, 2]], &[&[0], &[1, 2]], &[&[0], &[1], &[2]]];
    let fit = |rows: &[&[usize]]| {
        let mut scale = f64::INFINITY;
        for row in rows {
            let fixed = 2.0 * OUTER + row.len() as f64 * (AXIS_W + PAD_R);
            let data: f64 = row.iter().map(|&p| extents[p].0).sum();
            scale = scale.min((width - fixed) / data);
        }
        let fixed = TITLE_H + LEGEND_H + rows.len() as f64 * (CAPTION_H + AXIS_H);
        let data: f64 = rows
            .iter()
            .map(|row| row.iter().map(|&p| extents[p].1).fold(0.0, f64::max))
            .sum();
        scale.min((max_height - fixed) / data)
    };
    let (rows, scale) = arrangements
        .iter()
        .map(|rows| (*rows, fit(rows)))
        .filter(|(_, s)| s.is_finite() && *s > 0.0)
        .fold((arrangements[0], 0.0), |best, next| {
            if next.1 > best.1 * (1.0 + 1e-9) {
                next
            } else {
                best
            }
        });
    let px = |v: f64| (v * scale).round().clamp(1.0, f64::from(SNAPSHOT_SIZE.0)) as u32;
    let row_heights: Vec<f64> = rows
        .iter()
        .map(|row| {
            CAPTION_H
                + AXIS_H
                + row
                    .iter()
                    .map(|&p| f64::from(px(extents[p].1)))
                    .fold(0.0, f64::max)
        })
        .collect();
    let needed = TITLE_H + LEGEND_H + row_heights.iter().sum::<f64>();
    let height = needed
        .ceil()
        .clamp(f64::from(SNAPSHOT_MIN_HEIGHT), max_height);
    let mut panels = [PixelRect {
        x: 0,
        y: 0,
        w: 1,
        h: 1,
    }; 3];
    let mut y = TITLE_H + ((height - needed) / 2.0).max(0.0);
    for (row, row_h) in rows.iter().zip(&row_heights) {
        let cells: Vec<f64> = row
            .iter()
            .map(|&p| AXIS_W + f64::from(px(extents[p].0)) + PAD_R)
            .collect();
        let mut x = ((width - cells.iter().sum::<f64>()) / 2.0).max(OUTER);
        for (&p, cell) in row.iter().zip(&cells) {
            panels[p] = PixelRect {
                x: (x + AXIS_W) as i32,
                y: (y + CAPTION_H) as i32,
                w: px(extents[p].0),
                h: px(extents[p].1),
            };
            x += cell;
        }
        y += row_h;
    }
    SnapshotLayout {
        size: (SNAPSHOT_SIZE.0, height as u32),
        panels,
    }
}

/// One panel of [`snapshot_figure`].
struct SectionPanel<'a> {
    caption: &'a str,
    /// Range of the horizontal axis.
    u: (f64, f64),
    /// Range of the vertical axis.
    v: (f64, f64),
    u_period: Option<f64>,
    v_period: Option<f64>,
    labels: (&'a str, &'a str),
    /// Heights of the bottom and top walls, drawn as bars (the side view).
    walls: Option<(f64, f64)>,
}

/// The shifts of a disc's periodic images that reach into `[lo, hi)` (0 first).
fn image_shifts(c: f64, r: f64, (lo, hi): (f64, f64), period: Option<f64>) -> Vec<f64> {
    let mut shifts = vec![0.0];
    if let Some(l) = period {
        if c - r < lo {
            shifts.push(l);
        }
        if c + r > hi {
            shifts.push(-l);
        }
    }
    shifts
}

/// Paints the disc of centre `(cx, cy)` and radius `r` (pixels) into the RGB image
/// `buf` of `w × h` pixels, anti-aliased, with a darker rim of one pixel when the disc
/// is large enough for one; only the pixels of the image are touched (the clipping).
/// Returns how many pixels it touched.
fn paint_disc(
    buf: &mut [u8],
    (w, h): (usize, usize),
    (cx, cy): (f64, f64),
    r: f64,
    colour: RGBColor,
) -> usize {
    if !(cx.is_finite() && cy.is_finite() && r.is_finite() && r > 0.0) || buf.len() < 3 * w * h {
        return 0;
    }
    let span = |c: f64, n: usize| {
        let a = (c - r - 1.0).floor().clamp(0.0, n as f64) as usize;
        let b = (c + r + 1.0).ceil().clamp(0.0, n as f64) as usize;
        a..b
    };
    let rim = if r >= 3.0 { 1.0 } else { 0.0 };
    let fill = [colour.0, colour.1, colour.2].map(f64::from);
    let edge = fill.map(|c| 0.55 * c);
    let mut touched = 0;
    for j in span(cy, h) {
        for i in span(cx, w) {
            let d = (i as f64 + 0.5 - cx).hypot(j as f64 + 0.5 - cy);
            let cover = (r + 0.5 - d).clamp(0.0, 1.0);
            if cover <= 0.0 {
                continue;
            }
            let inner = (r - rim + 0.5 - d).clamp(0.0, 1.0);
            let at = 3 * (j * w + i);
            for (c, px) in buf[at..at + 3].iter_mut().enumerate() {
                let paint = edge[c] + (fill[c] - edge[c]) * inner;
                *px = (f64::from(*px) + (paint - f64::from(*px)) * cover).round() as u8;
            }
            touched += 1;
        }
    }
    touched
}

/// Rasterises the discs of one panel into its own image (clipped to the panel) and
/// draws it with its axes, frame, walls and caption.
fn section_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    rect: &PixelRect,
    view: &SectionPanel<'_>,
    discs: &[SectionDisc],
) -> Drawn {
    let (w, h) = (rect.w as usize, rect.h as usize);
    let (u, v) = (view.u, view.v);
    let sx = w as f64 / (u.1 - u.0);
    let sy = h as f64 / (v.1 - v.0);
    let mut image = vec![255u8; 3 * w * h];
    for d in discs {
        let colour = type_colour(d.grain_type);
        for du in image_shifts(d.u, d.radius, u, view.u_period) {
            for dv in image_shifts(d.v, d.radius, v, view.v_period) {
                let centre = ((d.u + du - u.0) * sx, (v.1 - (d.v + dv)) * sy);
                paint_disc(&mut image, (w, h), centre, d.radius * sx, colour);
            }
        }
    }
    if let Some(bitmap) =
        BitMapElement::with_owned_buffer((rect.x, rect.y), (rect.w, rect.h), image)
    {
        root.draw(&bitmap)?;
    }
    let (ax, ay) = (AXIS_W as i32, AXIS_H as i32);
    let area = root.clone().shrink(
        (rect.x - ax, rect.y),
        (rect.w + AXIS_W as u32, rect.h + AXIS_H as u32),
    );
    let mut chart = ChartBuilder::on(&area)
        .x_label_area_size(ay)
        .y_label_area_size(ax)
        .build_cartesian_2d(u.0..u.1, v.0..v.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(view.labels.0)
        .y_desc(view.labels.1)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()?;
    let (x0, y0) = (rect.x, rect.y);
    let (x1, y1) = (rect.x + rect.w as i32, rect.y + rect.h as i32);
    root.draw(&Rectangle::new(
        [(x0 - 1, y0 - 1), (x1, y1)],
        BLACK.mix(0.6).stroke_width(1),
    ))?;
    if let Some((bottom, top)) = view.walls {
        for z in [bottom, top] {
            let py = (f64::from(y0) + (v.1 - z) * sy).round();
            if py.is_finite() && py >= f64::from(y0 - 2) && py <= f64::from(y1 + 2) {
                let py = py as i32;
                root.draw(&Rectangle::new(
                    [(x0 - 1, py - 2), (x1, py + 2)],
                    BLACK.mix(0.8).filled(),
                ))?;
            }
        }
    }
    root.draw_text(
        view.caption,
        &TextStyle::from((FAMILY, 17).into_font()).color(&BLACK),
        (x0, y0 - CAPTION_H as i32 + 5),
    )?;
    Ok(())
}

/// The legend strip of [`snapshot_figure`]: one entry per grain type present (the
/// first seven; the colours repeat after seven types).
fn legend(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    types: &[(u32, f64)],
    size: (u32, u32),
) -> Drawn {
    const ENTRY_W: i32 = 190;
    let style = TextStyle::from((FAMILY, 16).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let yc = size.1 as i32 - (LEGEND_H / 2.0) as i32;
    let shown = &types[..types.len().min(TYPE_COLOURS.len())];
    let head = if types.is_empty() {
        "no grains".to_string()
    } else if shown.len() < types.len() {
        format!(
            "colour = grain type ({} more, colours repeat):",
            types.len() - shown.len()
        )
    } else {
        "colour = grain type:".to_string()
    };
    let head_w = 8 * head.chars().count() as i32 + 20;
    let total = head_w + ENTRY_W * shown.len() as i32;
    let mut x = ((size.0 as i32 - total) / 2).max(OUTER as i32);
    root.draw_text(&head, &style, (x, yc))?;
    x += head_w;
    for &(t, d) in shown {
        let colour = type_colour(t);
        root.draw(&Circle::new((x + 9, yc), 9, colour.filled()))?;
        root.draw(&Circle::new(
            (x + 9, yc),
            9,
            RGBColor(colour.0 / 2, colour.1 / 2, colour.2 / 2).stroke_width(1),
        ))?;
        root.draw_text(&format!("type {t} (d = {d:.3})"), &style, (x + 24, yc))?;
        x += ENTRY_W;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
