//! Tests of the snapshot figure and its section geometry.

use super::*;
use crate::figures::tests::{assert_png, decode_rgb};
use dem_core::Grain;
use dem_io::Boundary;

fn shear_box(l: f64) -> Domain {
    Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(l))
}

#[test]
fn snapshot_figure_draws_the_grains_by_type() {
    let dir = tempfile::tempdir().unwrap();
    let grains = Grains::from_grains(&[
        Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(2.0, 3.0, 2.0)),
        Grain::at_rest(2, 4, 1.106, 4.12, Vec3::new(6.0, 6.0, 6.0)),
        Grain::at_rest(3, 7, 2.0, 40.0, Vec3::new(9.0, 8.0, 9.0)),
        // left out, not a panic
        Grain::at_rest(4, 2, 0.6, 2.5, Vec3::new(f64::NAN, 1.0, 1.0)),
        Grain::at_rest(5, 2, f64::INFINITY, 2.5, Vec3::new(1.0, 1.0, 1.0)),
    ]);
    let path = dir.path().join("plots").join("snapshot.png");
    let size = snapshot_size(&shear_box(12.0)).unwrap();
    snapshot_figure(&grains, &shear_box(12.0), &path, "step 0").unwrap();
    assert_png(&path, size);
    // a grain far larger than the box is clipped, not rasterised at any size
    let big = Grains::from_grains(&[Grain::at_rest(1, 1, 1e12, 1.0, Vec3::new(6.0, 6.0, 6.0))]);
    let path = dir.path().join("big.png");
    snapshot_figure(&big, &shear_box(12.0), &path, "big").unwrap();
    assert_png(&path, size);
}

#[test]
fn snapshot_figure_of_no_grains_is_three_empty_panels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.png");
    snapshot_figure(&Grains::new(), &shear_box(12.0), &path, "empty").unwrap();
    // axes, walls, title and legend are drawn
    assert_png(&path, snapshot_size(&shear_box(12.0)).unwrap());
}

#[test]
fn snapshot_figure_of_a_flat_or_broken_box_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flat.png");
    let grains = Grains::from_grains(&[Grain::at_rest(1, 1, 0.5, 1.0, Vec3::zeros())]);
    for hi in [
        Vec3::new(12.0, 12.0, 0.0),
        Vec3::new(f64::NAN, 12.0, 12.0),
        Vec3::new(12.0, f64::INFINITY, 12.0),
    ] {
        let domain = Boundary::shear_cell().domain(Vec3::zeros(), hi);
        let err = snapshot_figure(&grains, &domain, &path, "flat").unwrap_err();
        assert!(matches!(err, PlotError::InvalidInput { .. }), "{err}");
        assert!(err.to_string().contains("extent"), "{err}");
    }
    assert!(!path.exists());
}

fn pixel(image: &((u32, u32), Vec<u8>), x: i32, y: i32) -> [u8; 3] {
    let at = 3 * (y as usize * image.0.0 as usize + x as usize);
    [image.1[at], image.1[at + 1], image.1[at + 2]]
}

fn grain(id: u64, t: u32, r: f64, p: (f64, f64, f64)) -> Grain {
    Grain::at_rest(id, t, r, 1.0, Vec3::new(p.0, p.1, p.2))
}

#[test]
fn the_side_cut_picks_the_grains_cut_by_the_mid_plane_as_sections() {
    let domain = shear_box(12.0);
    let planes = snapshot_planes(&Grains::new(), &domain);
    assert_eq!(planes.side_y, 6.0);
    let grains = Grains::from_grains(&[
        // centre on the plane: its full radius
        grain(1, 1, 1.0, (2.0, 6.0, 3.0)),
        // 0.6 from the plane: sqrt(1 − 0.36) = 0.8
        grain(2, 2, 1.0, (4.0, 6.6, 5.0)),
        // 0.6 on the other side
        grain(3, 3, 1.0, (5.0, 5.4, 7.0)),
        // 1.5 away: not cut
        grain(4, 4, 1.0, (6.0, 7.5, 5.0)),
        // touching the plane: not cut
        grain(5, 5, 1.0, (7.0, 5.0, 5.0)),
        // a large grain 3 away is cut: sqrt(16 − 9)
        grain(6, 7, 4.0, (8.0, 9.0, 6.0)),
        // far away
        grain(7, 1, 0.5, (1.0, 0.5, 1.0)),
        // not drawable: left out
        grain(8, 1, 0.5, (f64::NAN, 6.0, 1.0)),
        grain(9, 1, f64::INFINITY, (1.0, 6.0, 1.0)),
        grain(10, 1, 0.0, (1.0, 6.0, 1.0)),
        grain(11, 1, -1.0, (1.0, 6.0, 1.0)),
    ]);
    let discs = section_discs(&grains, &domain, SectionAxis::Y, planes.side_y);
    let picked: Vec<usize> = discs.iter().map(|d| d.index).collect();
    assert_eq!(picked, [0, 1, 2, 5]);
    let radii: Vec<f64> = discs.iter().map(|d| d.radius).collect();
    for (got, want) in radii.iter().zip([1.0, 0.8, 0.8, 7f64.sqrt()]) {
        assert!((got - want).abs() < 1e-12, "{radii:?}");
    }
    // drawn in the x–z plane, with their types
    assert_eq!((discs[1].u, discs[1].v, discs[1].grain_type), (4.0, 5.0, 2));
    assert_eq!((discs[3].u, discs[3].v, discs[3].grain_type), (8.0, 6.0, 7));
    // a plane that is not finite cuts nothing
    assert!(section_discs(&grains, &domain, SectionAxis::Y, f64::NAN).is_empty());
}

#[test]
fn sections_wrap_around_periodic_axes() {
    let periodic = shear_box(12.0);
    let open = Boundary::open().domain(Vec3::zeros(), Vec3::repeat(12.0));
    // the plane at y = 0.2 cuts a grain at y = 11.9 through the periodic boundary
    let grains = Grains::from_grains(&[
        grain(1, 1, 0.5, (3.0, 11.9, 4.0)),
        grain(2, 2, 0.5, (-0.5, 0.1, 4.0)),
    ]);
    let discs = section_discs(&grains, &periodic, SectionAxis::Y, 0.2);
    assert_eq!(discs.len(), 2);
    assert!((discs[0].radius - 0.4).abs() < 1e-12, "{discs:?}");
    assert!(
        (discs[1].radius - 0.24f64.sqrt()).abs() < 1e-12,
        "{discs:?}"
    );
    // an unwrapped x is wrapped into the box (periodic x)
    assert!((discs[1].u - 11.5).abs() < 1e-12, "{discs:?}");
    // without periodicity the far grain is not cut and x stays as it is
    let discs = section_discs(&grains, &open, SectionAxis::Y, 0.2);
    assert_eq!(discs.len(), 1);
    assert_eq!((discs[0].index, discs[0].u), (1, -0.5));
    // a z-plane: seen as (x, y), y wrapped
    let grains = Grains::from_grains(&[grain(1, 3, 0.5, (3.0, 12.25, 0.5))]);
    let discs = section_discs(&grains, &periodic, SectionAxis::Z, 0.5);
    assert_eq!(discs.len(), 1);
    assert!((discs[0].u - 3.0).abs() < 1e-12 && (discs[0].v - 0.25).abs() < 1e-12);
    // z is not periodic in the shear cell: a plane at the top cuts nothing at the bottom
    assert!(section_discs(&grains, &periodic, SectionAxis::Z, 11.9).is_empty());
}

#[test]
fn the_wall_planes_cut_every_grain_touching_a_wall() {
    // walls inside the box bounds
    let mut domain = shear_box(12.0);
    for w in &mut domain.walls {
        w.z = match w.side {
            WallSide::Bottom => 1.0,
            WallSide::Top => 11.0,
        };
    }
    let grains = Grains::from_grains(&[
        grain(1, 1, 0.5, (2.0, 2.0, 1.5)),
        grain(2, 7, 3.0, (6.0, 6.0, 4.0)),
        grain(3, 4, 1.0, (9.0, 9.0, 10.0)),
    ]);
    let planes = snapshot_planes(&grains, &domain);
    assert_eq!(
        planes,
        SnapshotPlanes {
            side_y: 6.0,
            bottom_z: 1.5,
            top_z: 10.5
        }
    );
    let bottom = section_discs(&grains, &domain, SectionAxis::Z, planes.bottom_z);
    assert_eq!(bottom.iter().map(|d| d.index).collect::<Vec<_>>(), [0, 1]);
    // the small grain through its centre, the large one in sqrt(2Rc − c²)
    assert!((bottom[0].radius - 0.5).abs() < 1e-12);
    assert!((bottom[1].radius - (2.0f64 * 3.0 * 0.5 - 0.25).sqrt()).abs() < 1e-12);
    let top = section_discs(&grains, &domain, SectionAxis::Z, planes.top_z);
    assert_eq!(top.iter().map(|d| d.index).collect::<Vec<_>>(), [2]);
    // no grains: half the smallest diameter of the paper's units, at the box bounds
    // when there are no walls
    let open = Boundary::open().domain(Vec3::zeros(), Vec3::repeat(12.0));
    let planes = snapshot_planes(&Grains::new(), &open);
    assert_eq!((planes.bottom_z, planes.top_z), (0.5, 11.5));
    // radii larger than the gap: the planes stay inside it
    let huge = Grains::from_grains(&[grain(1, 1, 100.0, (6.0, 6.0, 6.0))]);
    let planes = snapshot_planes(&huge, &shear_box(12.0));
    assert_eq!((planes.bottom_z, planes.top_z), (3.0, 9.0));
}

/// Checks a layout: every panel inside the canvas, clear of the title and the
/// legend and of the others, one scale, the box's aspect ratio.
fn check_layout(l: Vec3, aspect: bool) -> SnapshotLayout {
    let layout = snapshot_layout(l);
    let (w, h) = layout.size;
    assert_eq!(w, SNAPSHOT_SIZE.0);
    assert!(
        (SNAPSHOT_MIN_HEIGHT..=SNAPSHOT_SIZE.1).contains(&h),
        "{layout:?}"
    );
    let extents = [(l.x, l.z), (l.x, l.y), (l.x, l.y)];
    let cells: Vec<(f64, f64, f64, f64)> = layout
        .panels
        .iter()
        .map(|p| {
            (
                f64::from(p.x) - AXIS_W,
                f64::from(p.y) - CAPTION_H,
                f64::from(p.x) + f64::from(p.w) + PAD_R,
                f64::from(p.y) + f64::from(p.h) + AXIS_H,
            )
        })
        .collect();
    for (k, (p, c)) in layout.panels.iter().zip(&cells).enumerate() {
        assert!(c.0 >= 0.0 && c.2 <= f64::from(w), "{k}: {layout:?}");
        assert!(
            c.1 >= TITLE_H && c.3 <= f64::from(h) - LEGEND_H,
            "{k}: {layout:?}"
        );
        // aspect ratio: within a pixel of rounding
        let (a, b) = extents[k];
        let want = a / b;
        let got = f64::from(p.w) / f64::from(p.h);
        let slack = 2.0 * want / f64::from(p.w.min(p.h));
        let shaped = (got - want).abs() <= slack;
        assert!(shaped || !aspect, "{k}: {got} vs {want}: {layout:?}");
        // one scale for all panels
        let s0 = f64::from(layout.panels[0].w) / l.x;
        assert!(
            (f64::from(p.w) / a - s0).abs() * a <= 1.0 || !aspect,
            "{layout:?}"
        );
        for (j, d) in cells.iter().enumerate().skip(k + 1) {
            let apart = c.2 <= d.0 || d.2 <= c.0 || c.3 <= d.1 || d.3 <= c.1;
            assert!(apart, "panels {k} and {j} overlap: {layout:?}");
        }
    }
    layout
}

#[test]
fn the_snapshot_layout_keeps_the_box_shape_and_fits_the_canvas() {
    let l = 54.241;
    // the 13147-grain cube: a row of three square panels, grains of d = 1 readable
    let cube = check_layout(Vec3::repeat(l), true);
    assert!(f64::from(cube.panels[0].w) / l >= 8.0, "{cube:?}");
    // the elongated stacking box (x several times z): stacked full-width panels
    let long = check_layout(Vec3::new(5.0 * l, l, l), true);
    let p = long.panels;
    assert!(p[0].y < p[1].y && p[1].y < p[2].y, "{long:?}");
    assert!(p[0].w > SNAPSHOT_SIZE.0 * 3 / 4, "{long:?}");
    assert!(f64::from(p[0].w) / (5.0 * l) >= 5.0, "{long:?}");
    // the largest of the paper's boxes, a flat box, a tall one, a thin slice
    for l in [
        Vec3::repeat(247.26),
        Vec3::new(l, l, l / 10.0),
        Vec3::new(l, l, 5.0 * l),
        Vec3::new(l, l / 20.0, l),
    ] {
        check_layout(l, true);
    }
    // a box too thin for a pixel: a panel of one pixel, still inside the canvas
    let thin = check_layout(Vec3::new(1e-6, 1.0, 1e6), false);
    assert_eq!(thin.panels[1].h, 1);
}

#[test]
fn discs_are_painted_clipped_to_their_image() {
    let (w, h) = (40, 30);
    let mut buf = vec![255u8; 3 * w * h];
    let red = RGBColor(200, 0, 0);
    let n = paint_disc(&mut buf, (w, h), (20.0, 15.0), 8.0, red);
    let area = std::f64::consts::PI * 64.0;
    assert!(
        (n as f64) > area && (n as f64) < std::f64::consts::PI * 81.0,
        "{n}"
    );
    // the centre is the fill colour, a rim pixel darker, a corner untouched
    let at = |x: usize, y: usize| &buf[3 * (y * w + x)..3 * (y * w + x) + 3];
    assert_eq!(at(20, 15), [200, 0, 0]);
    assert!(at(20, 22)[0] < 200, "{:?}", at(20, 22));
    assert_eq!(at(0, 0), [255, 255, 255]);
    // half outside: only the pixels inside are painted
    let mut buf = vec![255u8; 3 * w * h];
    let n = paint_disc(&mut buf, (w, h), (0.0, 15.0), 8.0, red);
    assert!((n as f64) < 0.5 * std::f64::consts::PI * 81.0 + 20.0, "{n}");
    // huge or far or broken discs: no panic, nothing beyond the image
    for (c, r) in [
        ((20.0, 15.0), 1e300),
        ((-1e300, 1e300), 1e300),
        ((1e9, 1e9), 3.0),
        ((f64::NAN, 1.0), 3.0),
        ((1.0, 1.0), f64::INFINITY),
        ((1.0, 1.0), -2.0),
    ] {
        let mut buf = vec![255u8; 3 * w * h];
        assert!(paint_disc(&mut buf, (w, h), c, r, red) <= w * h);
    }
}

#[test]
fn snapshot_discs_stay_inside_their_panels() {
    let dir = tempfile::tempdir().unwrap();
    let domain = shear_box(12.0);
    // a grain larger than the box cut by every plane, and grains across the edges
    let grains = Grains::from_grains(&[
        grain(1, 5, 50.0, (6.0, 6.0, 6.0)),
        grain(2, 1, 2.0, (11.9, 6.0, 0.5)),
    ]);
    let path = dir.path().join("clip.png");
    snapshot_figure(&grains, &domain, &path, "clip").unwrap();
    let image = decode_rgb(&path);
    let layout = snapshot_layout(domain.lengths());
    assert_eq!(image.0, layout.size);
    let blue = type_colour(5);
    for p in layout.panels {
        let (cx, cy) = (p.x + p.w as i32 / 2, p.y + p.h as i32 / 2);
        assert_eq!(pixel(&image, cx, cy), [blue.0, blue.1, blue.2], "{p:?}");
        // right of the panel, beside it: white (the disc is clipped there)
        for y in [p.y + 10, cy, p.y + p.h as i32 - 10] {
            let x = p.x + p.w as i32 + PAD_R as i32 / 2;
            assert_eq!(pixel(&image, x, y), [255, 255, 255], "{p:?} at {x}, {y}");
        }
        // above the caption: white
        assert_eq!(pixel(&image, cx, p.y - CAPTION_H as i32 - 2), [255; 3]);
    }
}

#[test]
fn a_snapshot_of_an_elongated_box_has_the_fitted_size() {
    let dir = tempfile::tempdir().unwrap();
    let domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(120.0, 12.0, 12.0));
    let grains = Grains::from_grains(
        &(0..120)
            .map(|i| grain(i, 1 + i as u32 % 7, 0.5, (i as f64, 6.0, 6.0)))
            .collect::<Vec<_>>(),
    );
    let path = dir.path().join("long.png");
    snapshot_figure(&grains, &domain, &path, "long").unwrap();
    let size = snapshot_size(&domain).unwrap();
    assert_eq!(size.0, SNAPSHOT_SIZE.0);
    assert!(size.1 < SNAPSHOT_SIZE.1, "{size:?}");
    assert_png(&path, size);
    // a box that cannot be drawn has no size
    let flat = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(1.0, 1.0, 0.0));
    assert_eq!(snapshot_size(&flat), None);
}
