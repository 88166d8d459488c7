//! `rankine study`: variants run into resumable caches, `study.csv` and the charts are written,
//! a rerun skips finished variants and reproduces the table, `--variant` runs one task, and a
//! bad study file gets an error that names the file and the fix.

use crate::common;

const SCENE: &str = "particle_radius = 0.02\n[output]\nfps = 10.0\nend_time = 0.3\n\
    [[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.2, 0.2, 0.2]\n\
    [[boundary]]\nshape = \"container\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.6, 0.2, 0.4]\n";

const STUDY: &str = "name = \"tiny\"\nscene = \"scene.toml\"\n\
    charts = [\"energy\", \"energy_split\", \"sweep\", \"speed_accuracy\"]\n\
    [front]\nwidth = 0.2\n\
    [[variant]]\nname = \"iisph\"\nset = { \"turbulence.model\" = \"none\" }\n\
    [[variant]]\nname = \"dfsph_rankine\"\nlabel = \"DFSPH + Rankine\"\n\
    set = { \"solver.kind\" = \"dfsph\", \"turbulence.model\" = \"rankine\" }\n\
    [[variant]]\nname = \"micropolar\"\nset = { \"turbulence.model\" = \"micropolar\" }\n";

/// study.csv without the wall-time columns (the only ones that differ between runs).
fn reproducible(table: &str) -> Vec<String> {
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let skip: Vec<usize> = [
        "wall_seconds",
        "wall_per_simulated_second",
        "ns_per_particle_step",
    ]
    .iter()
    .map(|c| header.iter().position(|h| h == c).unwrap())
    .collect();
    table
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(k, _)| !skip.contains(k))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn study_runs_variants_writes_table_and_charts_and_resumes() {
    let dir = common::tempdir();
    common::write(dir.path(), "scene.toml", SCENE);
    let study = common::write(dir.path(), "tiny.toml", STUDY);
    let out = dir.path().join("out");
    let args = [
        "study",
        study.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    let o = common::rankine(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(out.join("study.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines[0], rankine::study::STUDY_HEADER);
    assert_eq!(lines.len(), 4, "{table}");
    for (line, (name, solver, model)) in lines[1..].iter().zip([
        ("iisph", "iisph", "none"),
        ("dfsph_rankine", "dfsph", "rankine"),
        ("micropolar", "iisph", "micropolar"),
    ]) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(
            (f[0], f[2], f[3], f[4]),
            (name, "ok", model, solver),
            "{line}"
        );
        assert_eq!(f[10], "0.3", "simulated time of {name}");
        // A front error was measured (the column reaches T = 0.3 sqrt(2 g / 0.2) = 2.1).
        assert!(f[18].parse::<f64>().unwrap() >= 0.0);
    }
    for chart in ["energy", "energy_split", "sweep", "speed_accuracy"] {
        let png = std::fs::read(out.join("charts").join(format!("{chart}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{chart}.png");
        let svg = std::fs::read_to_string(out.join("charts").join(format!("{chart}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("time (s)") || chart == "speed_accuracy");
        assert!(svg.contains("</svg>"));
    }
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    assert_eq!(series.lines().count(), 1 + 3 * 4, "3 variants x 4 frames");

    // A rerun finds every variant complete and reproduces the table.
    let o = common::rankine(&args);
    assert!(o.status.success());
    let again = std::fs::read_to_string(out.join("study.csv")).unwrap();
    assert_eq!(reproducible(&table), reproducible(&again));

    // One task of a job array: only that variant, no table.
    let out2 = dir.path().join("out2");
    let o = common::rankine(&[
        "study",
        study.to_str().unwrap(),
        "-o",
        out2.to_str().unwrap(),
        "--variant",
        "micropolar",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out2.join("variants/micropolar/stats.csv").exists());
    assert!(!out2.join("variants/iisph").exists());
    assert!(!out2.join("study.csv").exists());
    // The same variant's frames are bit-identical to the full study's.
    assert_eq!(
        common::frame_bytes(&out.join("variants/micropolar")),
        common::frame_bytes(&out2.join("variants/micropolar"))
    );
}

#[test]
fn bad_study_files_name_the_problem_and_the_fix() {
    let dir = common::tempdir();
    common::write(dir.path(), "scene.toml", SCENE);
    let cases = [
        ("scene = \"scene.toml\"\n", "no [[variant]]"),
        (
            "scene = \"scene.toml\"\n[[variant]]\nname = \"a b\"\n",
            "not a folder name",
        ),
        (
            "scene = \"scene.toml\"\n[[variant]]\nname = \"a\"\n[[variant]]\nname = \"a\"\n",
            "two variants are named",
        ),
        (
            "scene = \"scene.toml\"\n[[variant]]\nname = \"a\"\nset = { \"turbulence.beta\" = 7.0 }\n",
            "turbulence.beta",
        ),
        (
            "scene = \"missing.toml\"\n[[variant]]\nname = \"a\"\n",
            "missing.toml",
        ),
        (
            "scene = \"scene.toml\"\ncharts = [\"wake\"]\n[[variant]]\nname = \"a\"\n",
            "[wake]",
        ),
    ];
    for (k, (text, expect)) in cases.iter().enumerate() {
        let path = common::write(dir.path(), &format!("bad{k}.toml"), text);
        let o = common::rankine(&["study", path.to_str().unwrap(), "--quiet"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "case {k} was accepted");
        assert!(err.contains(expect), "case {k}: {err}");
        assert!(
            err.contains(&format!("bad{k}.toml")),
            "case {k} names no file: {err}"
        );
    }
}
