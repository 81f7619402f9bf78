//! Where the large spatula sets the dumpling's filling down on an ideal skin on the open mold, against where it was
//! aimed (`plan::filling_spot`): the measurement behind docs/dough.md's choice of a filling that slumps on the cell
//! whose table holds its plane. About a minute a case at the dumpling's 3 mm cells, so run by hand:
//!     cargo test --release -p robocook-executive --test filling_landing -- --ignored --nocapture
use nalgebra::{Point3, Vector3};
use robocook_core::ToolKind;
use robocook_executive::tasks::dumpling::plan::{FILLING_XY, filling_spot};
use robocook_sim::cell::SimCell;
use robocook_sim::{Material, scene};

/// The filling's landing off its aim (x, y), m: a 12 mm ball of `filling` at the dumpling's pick-up, a 7.5 cm disc of
/// dough `thickness` thick on the open mold, the table holding its plane or not.
fn landing(held: bool, filling: &str, thickness: f32) -> [f32; 2] {
    let dx = 0.003;
    let dough = scene::dough_block(Material::builtin("dough").unwrap(), dx, 0).unwrap();
    let mut cell = SimCell::with_dough(dough, 0, (64, 36)).unwrap();
    cell.hold_table_plane(held);
    cell.place_mold().unwrap();
    let c = robocook_core::tool::mold_spec().world_from_mold.translation.vector;
    let disc: Vec<Vector3<f32>> = scene::skin_on_mold(0.075, thickness, dx / 2.0, 0)
        .into_iter()
        .filter(|p| (p.x - c.x).hypot(p.y - c.y) <= 0.0375)
        .collect();
    cell.reshape_dough(disc).unwrap();
    cell.add_filling(FILLING_XY, 0.012, Material::builtin(filling).unwrap()).unwrap();
    let start = cell.dough().filling_start();
    let skin: Vec<Point3<f32>> = cell.dough().positions()[..start].iter().map(|p| Point3::from(*p)).collect();
    let (lo, hi) = robocook_core::point_cloud::bounds(&skin).unwrap();
    let spot = filling_spot(lo, hi, robocook_core::point_cloud::centroid(&skin).unwrap());
    cell.fetch(ToolKind::SpatulaLarge).unwrap();
    cell.act(&[spot[0] - FILLING_XY[0], spot[1] - FILLING_XY[1]], |_, _| ()).unwrap();
    let x = &cell.dough().positions()[start..];
    let landed = x.iter().sum::<Vector3<f32>>() / x.len() as f32;
    let off = [landed.x - spot[0], landed.y - spot[1]];
    eprintln!(
        "plane {} {filling} on a {:.1} mm skin: {:+.1}, {:+.1} mm off its aim",
        if held { "held" } else { "free" },
        thickness * 1e3,
        off[0] * 1e3,
        off[1] * 1e3
    );
    off
}

#[test]
#[ignore]
fn a_filling_that_slumps_lands_where_it_is_aimed_on_the_plane_held_cell() {
    // measured: plane free (-10.5, +3.3) mm; plane held, the ball rolls on off the skin (-51.4, +16.1); the paste
    // (-10.7, +6.1), as the plane-free cell's
    let free = landing(false, "filling", 0.0035);
    let ball = landing(true, "filling", 0.0035);
    let paste = landing(true, "filling_paste", 0.0035);
    let norm = |v: [f32; 2]| v[0].hypot(v[1]);
    assert!(norm(ball) > 0.03, "the ball rolled only {:.1} mm", norm(ball) * 1e3);
    assert!(norm(paste) < 0.015 && norm(free) < 0.015, "paste {paste:?}, plane free {free:?}");
}
