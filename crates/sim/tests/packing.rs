//! The particles fill the volume their deformation gradients say, under the tools that squeeze the dough against the
//! table, when the table holds the grid nodes on its plane ([`robocook_sim::Table::holds_plane`]): four large-roller
//! passes over a 7 cm, 12 mm disc, and the square press of the real initial block to half its height, at 4 mm cells.
//! With the table holding only the nodes strictly under it (the default still), the first roll packs the disc's
//! particles 3.3% closer and loses 5.4% of the volume the cameras see; the press 1.7% and 2.8%. Both measures also drift with the
//! dough's thickness in particles, by 2-3% between 6 and 3 layers on an undeformed lattice: the disc is thick enough
//! that the sheet keeps over 3 layers. Each line printed (`cargo test --release -p robocook-sim --test packing -- --nocapture`) is
//! the particles' spacing and the volume inside the dough's surface, each as a ratio to the start over what det F accounts for.
use nalgebra::Vector3;
use robocook_core::ToolKind;
use robocook_sim::cell::{CellConfig, SimCell, TableConfig};
use robocook_sim::packing::Packing;
use robocook_sim::{Material, scene};

const DX: f32 = 0.004;
/// The disc's thickness, mm.
const THICK_MM: i32 = 12;
/// How far the particles' spacing and the occupied volume may stray from what det F says.
const TOLERANCE: f64 = 0.03;

/// Prints the packing of `cell` against `start`; whether it is within [`TOLERANCE`] both ways.
fn within(what: &str, cell: &SimCell, start: &Packing) -> bool {
    let now = Packing::of(cell.dough());
    let change = now.relative_to(start);
    let x = cell.dough().dough_positions();
    let span = |a: usize| {
        let mut v: Vec<f32> = x.iter().map(|p| p[a]).collect();
        v.sort_by(f32::total_cmp);
        v[v.len() * 995 / 1000] - v[v.len() * 5 / 1000]
    };
    let line = format!(
        "{what}: spacing {:.2} mm (x{:.3} of det F's), surface volume {:.1} cm3 (x{:.3}), det F volume {:.1} cm3, \
         {:.1} x {:.1} cm",
        1e3 * now.spacing_m,
        change.spacing,
        1e6 * now.surface_volume_m3,
        change.volume,
        1e6 * now.j_volume_m3,
        100.0 * span(0),
        100.0 * span(1),
    );
    eprintln!("{line}");
    (change.spacing - 1.0).abs() < TOLERANCE && (change.volume - 1.0).abs() < TOLERANCE
}

/// The disc rolled four times, the table holding its plane or not: whether each step kept the packing.
fn rolls(holds_plane: bool) -> Vec<bool> {
    // a 7 cm disc at the dough's place, as a dense cloud of 1 mm
    let [cx, cy] = scene::DOUGH_CENTRE;
    let mut cloud = Vec::new();
    for i in -35..=35 {
        for j in -35..=35 {
            let (x, y) = (i as f32 * 0.001, j as f32 * 0.001);
            if x.hypot(y) <= 0.035 {
                cloud.extend((0..=THICK_MM).map(|k| Vector3::new(cx + x, cy + y, k as f32 * 0.001)));
            }
        }
    }
    let dough = scene::dough_from_cloud(Material::builtin("dough").unwrap(), DX, 0, &cloud).unwrap();
    // through the cell's config, as `--cell-config` with `[table] holds_plane` sets it
    let config = CellConfig { table: TableConfig { holds_plane }, ..CellConfig::default() };
    let mut cell = SimCell::with_dough(dough, 0, (64, 36)).unwrap().with_config(config).unwrap();
    assert_eq!(cell.dough().table.map(|t| t.holds_plane), Some(holds_plane));
    let start = Packing::of(cell.dough());
    cell.fetch(ToolKind::RollerLarge).unwrap();
    // from the centre out along +x, +y, -y and +x again (towards -x the roller's path ends out of the arm's reach near
    // its base), the roller at half the sheet's height each time
    let mut kept = Vec::new();
    for (k, theta) in [0.0f32, 90.0, -90.0, 0.0].into_iter().enumerate() {
        let (ext, _, _) = cell.dough_extent();
        cell.act(&[0.0, 0.0, 0.5 * ext.height_m, theta.to_radians()], |_, _| ()).unwrap();
        kept.push(within(&format!("roll {} (the table holding its plane: {holds_plane})", k + 1), &cell, &start));
    }
    kept
}

#[test]
fn four_rolls_keep_the_sheets_particles_as_far_apart_as_its_volume_says_when_the_table_holds_its_plane() {
    assert_eq!(rolls(true), [true; 4]);
    // the table holding only the nodes under it: the first roll packs the sheet already
    assert!(!rolls(false)[0], "the sheet kept its packing with the table's plane free");
}

#[test]
fn a_press_to_half_height_keeps_the_blocks_particles_as_far_apart_as_its_volume_says() {
    let mut cell = SimCell::new(Material::builtin("dough").unwrap(), DX, 0, (64, 36)).unwrap();
    cell.hold_table_plane(true);
    let start = Packing::of(cell.dough());
    cell.fetch(ToolKind::PressSquare).unwrap();
    let (ext, _, _) = cell.dough_extent();
    cell.act(&[0.0, 0.0, 0.5 * ext.height_m], |_, _| ()).unwrap();
    assert!(within("press to half height", &cell, &start));
}
