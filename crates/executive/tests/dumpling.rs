//! The dumpling's first stage in the simulated cell, through the whole chain: the cameras see the block, perception
//! gives its 300 particles, the knife's precoded planner finds the cut for the skin's volume, the knife cuts there,
//! and the piece beyond the cut holds about that volume.
use robocook_core::ToolKind;
use robocook_executive::tasks::dumpling::plan::{SKIN_VOLUME_M3, knife_cut};
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::Material;
use robocook_sim::cell::SimCell;

#[test]
fn the_knife_cuts_off_the_skins_volume_where_the_planner_plans_it_from_the_perceived_dough() {
    let dx = 0.004;
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), dx, 0, (640, 360)).unwrap();
    let frame = cell.observe();
    let mut perception = Perception::new(PerceptionParams::default()).unwrap();
    let particles = perception.perceive_frame(&frame).unwrap().particles;
    assert_eq!(particles.len(), 300);
    let x = knife_cut(&particles, SKIN_VOLUME_M3).unwrap();
    let hull = robocook_executive::tasks::dumpling::plan::volume_beyond(&particles, f32::MIN).unwrap();
    let lo = particles.iter().fold(nalgebra::Vector3::repeat(f32::MAX), |m, p| m.inf(&p.coords));
    let hi = particles.iter().fold(nalgebra::Vector3::repeat(f32::MIN), |m, p| m.sup(&p.coords));
    println!("perceived: hull {hull:.3e} m^3, box {lo:?} .. {hi:?}, the dough's {:.3e}", cell.dough().volume());
    let (_, c0, _) = cell.dough_extent();
    cell.fetch(ToolKind::CutterPlanar).unwrap();
    cell.act(&[x, 0.0], |_, _| ()).unwrap();
    // the piece beyond the blade's plane: its particles' rest volumes
    let beyond = cell.dough().positions().iter().filter(|p| p.x > c0.x + x).count();
    let volume = beyond as f32 * cell.dough().particle_volume();
    println!(
        "knife: cut at the dough's centre + {x:.4} m; the piece beyond holds {volume:.3e} m^3 ({beyond} particles), \
         the target {SKIN_VOLUME_M3:.1e}"
    );
    assert!((volume / SKIN_VOLUME_M3 - 1.0).abs() < 0.1, "{volume:.3e} m^3 beyond the cut");
}
