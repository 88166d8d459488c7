//! Energy: a sloshing closed tank with the Rankine refinement on comes to rest. The refinement
//! only converts rotational energy the particles lost into linear energy (its energy budget), so
//! it must not sustain the motion: the kinetic energy at the end is below 1 % of its peak (the
//! issue's bound), as without refinement. (Without the budget the dissipated-magnitude variant
//! pumped this tank to 27 % of its peak after 8 s: this test is what caught it.)

use crate::common;
use rankine::sim::World;

fn slosh(model: &str) -> (f64, f64, f64) {
    let scene = common::scene(&format!(
        "particle_radius = 0.0075\n[output]\nend_time = 8.0\n[turbulence]\nmodel = \"{model}\"\n\
         [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.15, 0.09, 0.2]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.09, 0.3]\n"
    ));
    let mut world = World::new(&scene).expect("world");
    let (mut peak, mut peak_t) = (0.0f64, 0.0);
    let end = scene.output.end_time;
    while world.time() < end - 1e-9 {
        world.step(end - world.time()).expect("stable");
        let ke = world.kinetic_energy();
        if ke > peak {
            peak = ke;
            peak_t = world.time();
        }
    }
    (peak, peak_t, world.kinetic_energy())
}

#[test]
fn sloshing_tank_with_refinement_comes_to_rest() {
    let (peak, t_peak, end) = slosh("rankine");
    let (peak0, _, end0) = slosh("none");
    println!(
        "sloshing: rankine peak {peak:.4} J at {t_peak:.2} s, end {end:.2e} J ({:.3} % of peak); none peak {peak0:.4} J, end {end0:.2e} J ({:.3} %)",
        100.0 * end / peak,
        100.0 * end0 / peak0
    );
    assert!(
        peak > 0.0 && end < 0.01 * peak,
        "kinetic energy at the end is {:.2} % of its peak",
        100.0 * end / peak
    );
}
