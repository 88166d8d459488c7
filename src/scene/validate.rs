//! Semantic checks of a parsed scene: every impossible value becomes a (field, message, fix).

use super::*;

type Problems = Vec<(String, String, String)>;

/// Largest `solver.shifting` accepted: from A = 50 on, D = A d |v| dt reaches the stability cap
/// D_max (`sim::shifting`) once a particle moves 0.12 % of a spacing per step (at the default
/// support), so larger values only mean "always at the cap".
const MAX_SHIFTING: f64 = 50.0;

struct Checker {
    out: Problems,
}

impl Checker {
    fn fail(
        &mut self,
        field: impl Into<String>,
        message: impl Into<String>,
        fix: impl Into<String>,
    ) {
        self.out.push((field.into(), message.into(), fix.into()));
    }

    fn positive(&mut self, field: &str, v: f64, unit: &str, example: &str) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(
                field,
                format!("must be a positive number ({unit}), got {v}"),
                format!("set e.g. {field} = {example}"),
            );
        }
    }

    fn non_negative(&mut self, field: &str, v: f64, unit: &str) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(
                field,
                format!("must be zero or positive ({unit}), got {v}"),
                format!("set {field} = 0 to disable it"),
            );
        }
    }

    fn finite3(&mut self, field: &str, v: [f64; 3]) {
        if v.iter().any(|c| !c.is_finite()) {
            self.fail(
                field,
                format!("has a non-finite component: {v:?}"),
                "give three finite numbers [x, y, z]",
            );
        }
    }

    fn ordered(&mut self, field: &str, min: [f64; 3], max: [f64; 3]) {
        self.finite3(&format!("{field}.min"), min);
        self.finite3(&format!("{field}.max"), max);
        if (0..3).any(|k| min[k] >= max[k]) {
            self.fail(
                format!("{field}.max"),
                format!("must exceed min in every component (min {min:?}, max {max:?})"),
                "swap or correct the corners so that min < max along x, y and z",
            );
        }
    }

    fn direction(&mut self, field: &str, v: [f64; 3]) {
        self.finite3(field, v);
        if v.iter().map(|c| c * c).sum::<f64>() < 1e-24 {
            self.fail(
                field,
                "is the zero vector",
                "give a non-zero direction, e.g. [0, 0, 1]",
            );
        }
    }
}

impl Checker {
    fn asset(&mut self, field: &str, path: &str, ext: &str) {
        let has_ext = std::path::Path::new(path)
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case(ext));
        if path.trim().is_empty() {
            self.fail(
                field,
                "is empty",
                format!("give the path of a .{ext} file, relative to the scene file"),
            );
        } else if !has_ext {
            self.fail(
                field,
                format!("`{path}` is not a .{ext} file"),
                format!("give the path of a .{ext} file (convert other formats in Blender first)"),
            );
        }
    }

    fn transform(&mut self, field: &str, t: &Transform) {
        self.positive(&format!("{field}.scale"), t.scale, "dimensionless", "1.0");
        self.finite3(&format!("{field}.rotation"), t.rotation);
        self.finite3(&format!("{field}.translation"), t.translation);
    }

    fn window(&mut self, field: &str, start: f64, stop: Option<f64>) {
        if !(start.is_finite() && start >= 0.0) {
            self.fail(
                format!("{field}.start"),
                format!("must be a time of zero or more (s), got {start}"),
                "set e.g. start = 0.0",
            );
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop > start) {
                self.fail(
                    format!("{field}.stop"),
                    format!("must be a time after start ({start} s), got {stop}"),
                    "make stop > start, or remove stop to keep going to the end",
                );
            }
        }
    }

    fn motion(&mut self, at: &str, m: &MotionSegment) {
        match m {
            MotionSegment::Translate {
                velocity,
                acceleration,
                start,
                stop,
                distance,
            } => {
                self.finite3(&format!("{at}.velocity"), *velocity);
                self.finite3(&format!("{at}.acceleration"), *acceleration);
                self.window(at, *start, *stop);
                if let Some(d) = distance {
                    self.positive(&format!("{at}.distance"), *d, "m", "0.5");
                    let moves = velocity.iter().chain(acceleration).any(|c| *c != 0.0);
                    if !moves {
                        self.fail(
                            format!("{at}.distance"),
                            "is set on a translation that does not move",
                            "give a velocity or an acceleration, or remove distance",
                        );
                    }
                }
            }
            MotionSegment::Rotate {
                angular_velocity,
                pivot,
                start,
                stop,
            } => {
                self.finite3(&format!("{at}.angular_velocity"), *angular_velocity);
                if let Some(p) = pivot {
                    self.finite3(&format!("{at}.pivot"), *p);
                }
                self.window(at, *start, *stop);
            }
            MotionSegment::Keyframes { keys } => {
                if keys.len() < 2 {
                    self.fail(
                        format!("{at}.keys"),
                        format!(
                            "has {} key(s); a keyframed motion needs at least two",
                            keys.len()
                        ),
                        "add keys with time, translation and rotation, or use kind = \"translate\"",
                    );
                }
                for (k, key) in keys.iter().enumerate() {
                    let f = format!("{at}.keys[{k}]");
                    self.finite3(&format!("{f}.translation"), key.translation);
                    self.finite3(&format!("{f}.rotation"), key.rotation);
                    if !(key.time.is_finite() && key.time >= 0.0) {
                        self.fail(
                            format!("{f}.time"),
                            format!("must be zero or more (s), got {}", key.time),
                            "give keys in increasing time from 0",
                        );
                    } else if k > 0 && key.time <= keys[k - 1].time {
                        self.fail(
                            format!("{f}.time"),
                            format!(
                                "({} s) is not after the previous key ({} s)",
                                key.time,
                                keys[k - 1].time
                            ),
                            "list keys in strictly increasing time",
                        );
                    }
                }
            }
        }
    }
}

/// All problems of `s`; empty when the scene is valid.
pub(super) fn check(s: &Scene) -> Problems {
    let mut c = Checker { out: Vec::new() };
    check_scene(&mut c, s);
    check_viscosity(&mut c, s);
    check_solver(&mut c, s);
    check_surface_tension(&mut c, s);
    check_initial_velocity(&mut c, s);
    check_turbulence(&mut c, s);
    check_divergence(&mut c, s);
    check_fluid(&mut c, s);
    check_boundaries(&mut c, s);
    check_emitters(&mut c, s);
    check_resources(&mut c, s);
    c.out
}

/// Checks the top-level fields, `[output]` and `domain`.
fn check_scene(c: &mut Checker, s: &Scene) {
    if s.name.chars().any(char::is_control) {
        c.fail(
            "name",
            format!("has a control character: {:?}", s.name),
            "use a name on one line without tabs or newlines",
        );
    }
    c.positive("particle_radius", s.particle_radius, "m", "0.01");
    if s.particle_radius.is_finite() && s.particle_radius > 1.0 {
        c.fail(
            "particle_radius",
            format!("{} m is not a plausible particle radius", s.particle_radius),
            "particle radii are millimetres to centimetres, e.g. 0.01",
        );
    }
    c.positive("rest_density", s.rest_density, "kg/m^3", "1000.0");
    c.finite3("gravity", s.gravity);
    if !(s.support_factor.is_finite() && (2.5..=8.0).contains(&s.support_factor)) {
        c.fail(
            "support_factor",
            format!(
                "must lie in 2.5..8 particle radii, got {}",
                s.support_factor
            ),
            "use the default 4.0",
        );
    }
    c.positive("output.fps", s.output.fps, "frames per second", "30.0");
    if !(s.output.end_time.is_finite() && s.output.end_time >= 0.0) {
        c.fail(
            "output.end_time",
            format!("must be zero or positive (s), got {}", s.output.end_time),
            "set e.g. output.end_time = 2.0",
        );
    } else if s.output.fps.is_finite() && s.output.end_time * s.output.fps > 1.0e6 {
        c.fail(
            "output.end_time",
            "asks for more than a million frames",
            "lower output.fps or output.end_time",
        );
    }
    if let Some(d) = &s.domain {
        c.ordered("domain", d.min, d.max);
    }
}

/// Checks `[viscosity]`.
fn check_viscosity(c: &mut Checker, s: &Scene) {
    let v = &s.viscosity;
    c.non_negative(
        "viscosity.coefficient",
        v.coefficient,
        "m^2/s for artificial, dimensionless for xsph",
    );
    if v.model == ViscosityModel::Xsph && v.coefficient > 1.0 {
        c.fail(
            "viscosity.coefficient",
            format!("XSPH epsilon must lie in 0..1, got {}", v.coefficient),
            "use e.g. 0.05",
        );
    }
    c.non_negative("viscosity.boundary", v.boundary, "m^2/s");
}

/// Checks `[solver]`.
fn check_solver(c: &mut Checker, s: &Scene) {
    let sv = &s.solver;
    if !(sv.max_avg_density_error.is_finite()
        && sv.max_avg_density_error > 0.0
        && sv.max_avg_density_error <= 0.1)
    {
        c.fail(
            "solver.max_avg_density_error",
            format!(
                "must be a fraction in (0, 0.1], got {} (0.001 = 0.1 %)",
                sv.max_avg_density_error
            ),
            "use the default 0.001",
        );
    }
    if !(sv.peak_density_error.is_finite() && (0.0..=1.0).contains(&sv.peak_density_error)) {
        c.fail(
            "solver.peak_density_error",
            format!(
                "must be a fraction in 0..1 (0 disables it), got {}",
                sv.peak_density_error
            ),
            "use the default 0.01",
        );
    }
    if !(sv.max_compression.is_finite() && (0.0..=1.0).contains(&sv.max_compression)) {
        c.fail(
            "solver.max_compression",
            format!(
                "must be a fraction in 0..1 (0 disables it), got {}",
                sv.max_compression
            ),
            "use 0.02 (2 %) or leave it out",
        );
    } else if sv.max_compression > 0.0
        && (sv.max_compression <= sv.peak_density_error
            || sv.max_compression <= sv.max_avg_density_error)
    {
        c.fail(
            "solver.max_compression",
            format!(
                "{} does not exceed what the pressure solve itself allows (peak_density_error {}, max_avg_density_error {}): every step would be taken again",
                sv.max_compression, sv.peak_density_error, sv.max_avg_density_error
            ),
            "use a larger value, such as twice peak_density_error",
        );
    }
    if !(sv.shifting.is_finite() && (0.0..=MAX_SHIFTING).contains(&sv.shifting)) {
        c.fail(
            "solver.shifting",
            format!(
                "must be a coefficient in 0..{MAX_SHIFTING} (0 turns shifting off), got {}",
                sv.shifting
            ),
            "use 4 or leave it out",
        );
    }
    if sv.max_iterations == 0 {
        c.fail(
            "solver.max_iterations",
            "must be at least 1",
            "use the default 100",
        );
    }
    if sv.max_iterations > 100_000 {
        c.fail(
            "solver.max_iterations",
            format!(
                "{} is more than 100,000 iterations per step: a solve that has not converged by then will not",
                sv.max_iterations
            ),
            "use the default 100 (or at most 100000)",
        );
    }
    if sv.min_iterations > sv.max_iterations {
        c.fail(
            "solver.min_iterations",
            format!(
                "({}) exceeds solver.max_iterations ({})",
                sv.min_iterations, sv.max_iterations
            ),
            "lower min_iterations or raise max_iterations",
        );
    }
    if !(sv.omega.is_finite() && sv.omega > 0.0 && sv.omega <= 1.0) {
        c.fail(
            "solver.omega",
            format!("relaxed Jacobi factor must lie in (0, 1], got {}", sv.omega),
            "use the default 0.5",
        );
    }
    if !(sv.cfl_factor.is_finite() && sv.cfl_factor > 0.0 && sv.cfl_factor <= 1.0) {
        c.fail(
            "solver.cfl_factor",
            format!("must lie in (0, 1], got {}", sv.cfl_factor),
            "use the default 0.4",
        );
    }
    c.positive("solver.dt_min", sv.dt_min, "s", "1e-5");
    if let Some(dt_max) = sv.dt_max {
        c.positive("solver.dt_max", dt_max, "s", "2e-3");
    }
    if sv.dt_min > s.dt_max() {
        c.fail(
            "solver.dt_min",
            format!(
                "({}) exceeds the largest step ({} s)",
                sv.dt_min,
                s.dt_max()
            ),
            "make solver.dt_min <= solver.dt_max",
        );
    }
    if let Some(dt) = sv.dt {
        c.positive("solver.dt", dt, "s", "0.001");
        if dt.is_finite() && dt > 0.1 {
            c.fail(
                "solver.dt",
                format!("{dt} s is far too large for SPH"),
                "use a step of about 0.4 * 2r / (expected max speed), e.g. 0.001",
            );
        }
    }
    c.non_negative("solver.max_speed", sv.max_speed, "m/s");
    if !(sv.max_density_ratio.is_finite() && sv.max_density_ratio > 1.0) {
        c.fail(
            "solver.max_density_ratio",
            format!("must exceed 1, got {}", sv.max_density_ratio),
            "use the default 1.5",
        );
    }
}

/// Checks `[surface_tension]`.
fn check_surface_tension(c: &mut Checker, s: &Scene) {
    c.non_negative(
        "surface_tension.coefficient",
        s.surface_tension.coefficient,
        "dimensionless (Akinci 2013 gamma)",
    );
    if s.surface_tension.model == SurfaceTensionModel::Akinci
        && s.surface_tension.coefficient == 0.0
    {
        c.fail(
            "surface_tension.coefficient",
            "is 0, so model = \"akinci\" would do nothing",
            "set a coefficient, e.g. 0.5, or remove the [surface_tension] table",
        );
    }
}

/// Checks `[initial_velocity]`.
fn check_initial_velocity(c: &mut Checker, s: &Scene) {
    if let Some(InitialVelocity::TaylorGreen {
        speed,
        cell,
        origin,
    }) = &s.initial_velocity
    {
        if !speed.is_finite() {
            c.fail(
                "initial_velocity.speed",
                format!("must be a finite speed (m/s), got {speed}"),
                "give the vortices' peak speed, e.g. 0.1",
            );
        }
        c.positive("initial_velocity.cell", *cell, "m", "0.2");
        if origin.iter().any(|o| !o.is_finite()) {
            c.fail(
                "initial_velocity.origin",
                format!("must be a finite point (m), got {origin:?}"),
                "give the cell corner, e.g. [0, 0, 0]",
            );
        }
    }
}

/// Most steps between two give-backs of the refinement (`turbulence.interval`): beyond it a
/// burst gives back what tens of steps dissipated at once.
const MAX_INTERVAL: u32 = 64;

/// Checks `[turbulence]`.
fn check_turbulence(c: &mut Checker, s: &Scene) {
    let t = &s.turbulence;
    if !(t.beta.is_finite() && (0.0..=1.0).contains(&t.beta)) {
        c.fail(
            "turbulence.beta",
            format!("must lie in 0..1 (Eq. 11), got {}", t.beta),
            "use the paper's 0.6",
        );
    }
    c.positive("turbulence.alpha", t.alpha, "dimensionless", "1.25643");
    if let Some(nu) = t.nu {
        c.non_negative("turbulence.nu", nu, "m^2/s");
    }
    if t.core == CoreRadius::Lattice && t.nu.is_some() {
        c.fail(
            "turbulence.nu",
            "is used only by core = \"oseen\" (Eq. 11); with the default core = \"lattice\" it would do nothing (scenes written before 2026-12-16 set it for the old Eq. 11 core)",
            "delete turbulence.nu, or set turbulence.core = \"oseen\" to cap the core with Eq. 11",
        );
    }
    let oseen_nu = t
        .nu
        .or((s.viscosity.model == ViscosityModel::Artificial).then_some(s.viscosity.coefficient));
    if t.model == TurbulenceModel::Rankine && t.core == CoreRadius::Oseen && oseen_nu == Some(0.0) {
        c.fail(
            "turbulence.nu",
            "is 0 under core = \"oseen\", so Eq. 11 gives r_c = 0 and the refinement would do nothing",
            "set turbulence.nu (m^2/s, e.g. 0.01) or a positive viscosity.coefficient, or use core = \"lattice\"",
        );
    }
    if t.model == TurbulenceModel::Rankine
        && t.core == CoreRadius::Oseen
        && t.nu.is_none()
        && s.viscosity.model != ViscosityModel::Artificial
    {
        c.fail(
            "turbulence.nu",
            "is needed by core = \"oseen\" (Eq. 11), and the fluid has no kinematic viscosity to default to (viscosity.model is not \"artificial\")",
            "set turbulence.nu in m^2/s, or use the default core = \"lattice\"",
        );
    }
    if let Some(nu) = t.physical_nu {
        if !(nu.is_finite() && nu >= 0.0) {
            c.fail(
                "turbulence.physical_nu",
                format!("must be zero or positive (m^2/s), got {nu}"),
                "set it in m^2/s (1e-6 for water), or delete it to keep back the loss of viscosity.coefficient",
            );
        }
        if t.induction != Induction::Potential {
            c.fail(
                "turbulence.physical_nu",
                "is used only by induction = \"potential\"; with the default Rankine sum it would do nothing",
                "delete turbulence.physical_nu, or set turbulence.induction = \"potential\"",
            );
        }
    }
    if t.induction == Induction::Potential && t.core == CoreRadius::Oseen {
        c.fail(
            "turbulence.core",
            "sets the Rankine sum's core radius, and induction = \"potential\" has no core radius",
            "delete turbulence.core (and turbulence.nu), or use the default induction = \"sum\"",
        );
    }
    if t.induction == Induction::Potential && t.model != TurbulenceModel::Rankine {
        c.fail(
            "turbulence.induction",
            "is a setting of the Rankine refinement, and turbulence.model is not \"rankine\"",
            "delete turbulence.induction, or set turbulence.model = \"rankine\"",
        );
    }
    if let Some(k) = t.interval {
        if !(1..=MAX_INTERVAL).contains(&k) {
            c.fail(
                "turbulence.interval",
                format!("must lie in 1..{MAX_INTERVAL} steps, got {k}"),
                "use 1 (refine every step), 3 (the default) or another small count",
            );
        }
        if k != 1 && t.model != TurbulenceModel::Rankine {
            c.fail(
                "turbulence.interval",
                "is a setting of the Rankine refinement, and turbulence.model is not \"rankine\"",
                "delete turbulence.interval, or set turbulence.model = \"rankine\"",
            );
        }
    }
    c.non_negative("turbulence.epsilon", t.epsilon, "m/s");
    c.non_negative("turbulence.nu_t", t.nu_t, "m^2/s");
    c.non_negative("turbulence.inverse_inertia", t.inverse_inertia, "1/m^2");
    c.non_negative("turbulence.zeta", t.zeta, "m^2");
    if t.zeta * t.inverse_inertia > 1.0 {
        c.fail(
            "turbulence.zeta",
            format!(
                "times turbulence.inverse_inertia is {} > 1: the angular velocity smoothing would overshoot and oscillate",
                t.zeta * t.inverse_inertia
            ),
            "keep zeta * inverse_inertia at most 1 (defaults 0.1 and 0.5)",
        );
    }
}

/// Checks `solver.divergence_tolerance` (DFSPH).
fn check_divergence(c: &mut Checker, s: &Scene) {
    c.non_negative(
        "solver.divergence_tolerance",
        s.solver.divergence_tolerance,
        "fraction of rho0 per step",
    );
}

/// Checks the `[[fluid]]` blocks.
fn check_fluid(c: &mut Checker, s: &Scene) {
    if s.fluid.is_empty() && s.emitter.is_empty() {
        c.fail(
            "fluid",
            "the scene has no fluid and no emitter",
            "add a [[fluid]] block (e.g. shape = \"box\" with min and max) or an [[emitter]]",
        );
    }
    for (i, f) in s.fluid.iter().enumerate() {
        let at = format!("fluid[{i}]");
        match f {
            FluidBlock::Box(b) => {
                c.ordered(&at, b.min, b.max);
                c.finite3(&format!("{at}.velocity"), b.velocity);
            }
            FluidBlock::Sphere(b) => {
                c.finite3(&format!("{at}.center"), b.center);
                c.positive(&format!("{at}.radius"), b.radius, "m", "0.1");
                c.finite3(&format!("{at}.velocity"), b.velocity);
            }
            FluidBlock::Mesh(b) => {
                c.asset(&format!("{at}.path"), &b.path, "obj");
                c.transform(&format!("{at}.transform"), &b.transform);
                c.finite3(&format!("{at}.velocity"), b.velocity);
            }
        }
    }
}

/// Checks the `[[boundary]]` solids.
fn check_boundaries(c: &mut Checker, s: &Scene) {
    for (i, b) in s.boundary.iter().enumerate() {
        let at = format!("boundary[{i}]");
        match b {
            Boundary::Container(b) => c.ordered(&at, b.min, b.max),
            Boundary::Box(b) => c.ordered(&at, b.min, b.max),
            Boundary::Sphere(b) => {
                c.finite3(&format!("{at}.center"), b.center);
                c.positive(&format!("{at}.radius"), b.radius, "m", "0.1");
            }
            Boundary::Cylinder(b) => {
                c.finite3(&format!("{at}.base"), b.base);
                c.direction(&format!("{at}.axis"), b.axis);
                c.positive(&format!("{at}.radius"), b.radius, "m", "0.05");
                c.positive(&format!("{at}.height"), b.height, "m", "0.5");
            }
            Boundary::Plane(b) => {
                c.finite3(&format!("{at}.point"), b.point);
                c.direction(&format!("{at}.normal"), b.normal);
                c.positive(&format!("{at}.size"), b.size, "m", "1.0");
            }
            Boundary::Hemisphere(b) => {
                c.finite3(&format!("{at}.center"), b.center);
                c.positive(&format!("{at}.radius"), b.radius, "m", "0.1");
                c.direction(&format!("{at}.axis"), b.axis);
            }
            Boundary::Mesh(b) => {
                c.asset(&format!("{at}.path"), &b.path, "obj");
                c.transform(&format!("{at}.transform"), &b.transform);
            }
            Boundary::Vdb(b) => {
                c.asset(&format!("{at}.path"), &b.path, "vdb");
                c.transform(&format!("{at}.transform"), &b.transform);
            }
        }
        for (k, m) in b.motion().iter().enumerate() {
            c.motion(&format!("{at}.motion[{k}]"), m);
        }
        if let Some(rho) = b.density() {
            c.positive(&format!("{at}.density"), rho, "kg/m^3", "500.0");
            if rho.is_finite() && rho > 0.0 && rho < 0.2 * s.rest_density {
                c.fail(
                    format!("{at}.density"),
                    format!("{rho} kg/m^3 is below a fifth of the fluid's rest density; the explicit coupling is unstable for such light solids"),
                    "use at least 0.2 rest_density (e.g. 200 for water), or script the motion",
                );
            }
            if !b.motion().is_empty() {
                c.fail(
                    format!("{at}.density"),
                    "is set on a solid that also has a scripted motion",
                    "remove either density (scripted solid) or the [[boundary.motion]] entries (free solid)",
                );
            }
        }
    }
}

/// Checks the `[[emitter]]` nozzles and `[[sink]]` boxes.
fn check_emitters(c: &mut Checker, s: &Scene) {
    for (i, e) in s.emitter.iter().enumerate() {
        let at = format!("emitter[{i}]");
        let (center, direction, speed, start, stop) = match e {
            Emitter::Rectangle(n) => {
                c.positive(&format!("{at}.width"), n.width, "m", "0.1");
                c.positive(&format!("{at}.height"), n.height, "m", "0.1");
                for (f, v) in [("width", n.width), ("height", n.height)] {
                    if v.is_finite() && v < 2.0 * s.particle_radius {
                        c.fail(
                            format!("{at}.{f}"),
                            format!("{v} m is narrower than one particle diameter ({} m)", 2.0 * s.particle_radius),
                            "make the nozzle at least one particle diameter wide, or lower particle_radius",
                        );
                    }
                }
                (n.center, n.direction, n.speed, n.start, n.stop)
            }
            Emitter::Circle(n) => {
                c.positive(&format!("{at}.radius"), n.radius, "m", "0.05");
                if n.radius.is_finite() && n.radius < s.particle_radius {
                    c.fail(
                        format!("{at}.radius"),
                        format!("{} m is smaller than the particle radius ({} m)", n.radius, s.particle_radius),
                        "make the nozzle radius at least one particle radius, or lower particle_radius",
                    );
                }
                (n.center, n.direction, n.speed, n.start, n.stop)
            }
        };
        c.finite3(&format!("{at}.center"), center);
        c.direction(&format!("{at}.direction"), direction);
        c.positive(&format!("{at}.speed"), speed, "m/s", "1.0");
        c.window(&at, start, stop);
    }
    for (i, k) in s.sink.iter().enumerate() {
        let Sink::Box(b) = k;
        c.ordered(&format!("sink[{i}]"), b.min, b.max);
    }
}

/// Checks the particle count, once everything else is valid: a typo in the radius must not allocate the machine away.
fn check_resources(c: &mut Checker, s: &Scene) {
    if c.out.is_empty() {
        let cell = (2.0 * s.particle_radius).powi(3);
        let volume: f64 = s
            .fluid
            .iter()
            .map(|f| match f {
                FluidBlock::Box(b) => (0..3).map(|k| b.max[k] - b.min[k]).product(),
                FluidBlock::Sphere(b) => 4.0 / 3.0 * std::f64::consts::PI * b.radius.powi(3),
                // Checked against its real volume when the world is built from the loaded mesh (sim::World::with_assets).
                FluidBlock::Mesh(_) => 0.0,
            })
            .sum();
        let n = volume / cell;
        if n > 5.0e7 {
            c.fail(
                "particle_radius",
                format!("the fluid volume needs about {n:.2e} particles, more than 50 million"),
                "raise particle_radius or shrink the fluid blocks",
            );
        }
    }
}
