//! Seeded golden digests of a few simulations: a press and a rod pinch through the arm (8 mm cells). The solver is
//! deterministic (the same bits on any number of threads and on every vector width), so any change of its output
//! changes a digest here. A commit that changes the physics on purpose updates the digest and says why; one that
//! changes it by accident fails here. (A collection episode's digest is in the executive's `tests/cli.rs`.)
use robocook_core::ToolKind;
use robocook_sim::Material;
use robocook_sim::cell::SimCell;

/// FNV-1a over the particles' coordinates' bits.
pub fn digest(points: &[nalgebra::Vector3<f32>]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in points.iter().flat_map(|p| [p.x, p.y, p.z]) {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn after(tool: ToolKind, params: &[f32]) -> u64 {
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), 0.008, 0, (16, 16)).unwrap();
    cell.fetch(tool).unwrap();
    cell.act(params, |_, _| ()).unwrap();
    digest(cell.dough().positions())
}

fn check(what: &str, got: u64, golden: u64) {
    assert_eq!(
        got, golden,
        "{what}: the simulation's output changed (digest {got:#018x}, golden {golden:#018x}). If the change is meant, \
         set the golden digest to the new one and say in the commit what changed in the physics and why"
    );
}

#[test]
fn a_press_is_what_it_was() {
    check("a square press to 1.2 cm", after(ToolKind::PressSquare, &[0.0, 0.0, 0.012]), PRESS);
}

#[test]
fn a_rod_pinch_is_what_it_was() {
    check("a rod pinch to 1 cm", after(ToolKind::GripperSymRod, &[0.0, std::f32::consts::FRAC_PI_4, 0.01]), PINCH);
}

const PRESS: u64 = 0x198b_6d3f_4913_2cec;
const PINCH: u64 = 0x5e69_b6eb_5a3d_f0e2;
