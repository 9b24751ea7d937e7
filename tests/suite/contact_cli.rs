//! `padgrip limit-curve` and `padgrip grip-force` end to end.

use crate::support::cli::padgrip;

#[test]
fn limit_curve_shows_the_paper_line_leaving_the_curve() {
    let dir = crate::support::tempdir().unwrap();
    let csv = dir.path().join("lc.csv");
    let svg = dir.path().join("lc.svg");
    let out = padgrip()
        .args([
            "limit-curve",
            "--radius",
            "0.025",
            "--mu",
            "0.8",
            "--normal-force",
            "2",
        ])
        .args(["--cop", "0.00625,0", "--points", "180"])
        .arg("--csv")
        .arg(&csv)
        .arg("--plot")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    // Closed forms for |P| = R/4, μ f_n = 1.6 N: A_n = (1.6, 10), D_I =
    // (0.5333, 26.667), B_n = 2·1.6·(2/16 − 1)R/(1 − 3) = 35 N·mm.
    assert!(text.contains("A_n = (1.6000 N, 10.0000 N·mm)"), "{text}");
    assert!(text.contains("D_I = (0.5333 N, 26.6667 N·mm)"), "{text}");
    assert!(text.contains("B_n = (0 N, 35.0000 N·mm)"), "{text}");
    let line = text
        .lines()
        .find(|l| l.contains("paper CoP line A_n-B_n"))
        .unwrap();
    // B_n end outside by B_n/C_I = 1.42; the force end is A_n, on the curve.
    assert!(line.contains("OUTSIDE"), "{line}");
    assert!(
        line.contains(": 1.423 ") && line.ends_with(" 1.000"),
        "{line}"
    );
    let mirrored = text
        .lines()
        .find(|l| l.contains("paper CoP line, mirrored"))
        .unwrap();
    // Opposed moment: outside along the whole line, f_n*/f_n > 1 everywhere.
    let prof: Vec<f64> = mirrored
        .rsplit(": ")
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(prof.len(), 5);
    assert!(prof.iter().all(|&r| r > 1.2), "{mirrored}");
    let c = std::fs::read_to_string(&csv).unwrap();
    assert!(c.starts_with("series,f_y_n,tau_nm\n"));
    let exact: Vec<(f64, f64)> = c
        .lines()
        .filter(|l| l.starts_with("exact,"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
            (v[0], v[1])
        })
        .collect();
    assert_eq!(exact.len(), 181);
    // Largest moment of the slice within sampling of ⅔ μ f_n R.
    let tmax = exact.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    assert!((tmax - 2.0 / 3.0 * 1.6 * 0.025).abs() < 1e-5, "{tmax}");
    assert!(c.contains("\ncop-line,"));
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.starts_with("<svg") && s.contains("<polyline") && s.trim_end().ends_with("</svg>"));
    // The labelled chart: title, axes, one legend row per drawn series and
    // the paper's three points as red markers (+ their legend sample).
    assert!(
        s.contains(">Limit curve f_x = 0: R = 25 mm, μ = 0.8, f_n = 2 N, |CoP| = 0.25 R</text>")
    );
    assert!(s.contains(">friction force f_y [N]</text>"));
    assert!(s.contains(">moment about pad centre τ [N·mm]</text>"));
    for label in [
        "exact limit curve",
        "uniform line A0-B0",
        "paper A_n-B_n",
        "paper, |τ| mirrored",
        "Howe-Cutkosky ellipse",
        "edge contact",
        "A_n, D_I, B_n",
    ] {
        assert!(s.contains(&format!(">{label}</text>")), "{label}");
    }
    assert_eq!(s.matches(r##"<circle"##).count(), 4, "{s}");
    assert_eq!(s.matches(r##"fill="#d62728""##).count(), 4, "{s}");
}

#[test]
fn limit_curve_png() {
    let dir = crate::support::tempdir().unwrap();
    let png = dir.path().join("lc.png");
    let out = padgrip()
        .args([
            "limit-curve",
            "--cop",
            "0,0.004",
            "--points",
            "72",
            "--plot",
        ])
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b = std::fs::read(&png).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
    assert!(b.len() > 5000);
}

#[test]
fn limit_curve_bad_input_exits_2_and_writes_nothing() {
    let dir = crate::support::tempdir().unwrap();
    let csv = dir.path().join("x.csv");
    for (args, needle) in [
        (vec!["--radius", "0"], "radius"),
        (vec!["--radius", "-0.01"], "radius"),
        (vec!["--mu", "0"], "mu"),
        (vec!["--mu", "NaN"], "mu"),
        (vec!["--normal-force", "-2"], "normal-force"),
        (vec!["--cop", "0.03,0"], "not inside the pad"),
        (vec!["--cop", "NaN,0"], "cop.x"),
        (vec!["--cop", "0.01"], "--cop"),
        (vec!["--method", "magic"], "--method"),
        (vec!["--plot", "x.pdf"], "--plot"),
    ] {
        let out = padgrip()
            .arg("limit-curve")
            .args(&args)
            .arg("--csv")
            .arg(&csv)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!csv.exists(), "{args:?} wrote a file");
    }
}

#[test]
fn grip_force_prints_every_method_with_exact_marked() {
    let out = padgrip()
        .args([
            "grip-force",
            "--mass",
            "0.2",
            "--com-offset",
            "0.02,0,0",
            "--cop",
            "0.00625,0",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for m in ["* exact", "uniform-line", "cop-line", "ellipsoid", "edge"] {
        assert!(text.contains(m), "{m}: {text}");
    }
    assert!(text.contains("would start to slip rotating about"));
}

#[test]
fn grip_force_json_matches_the_library() {
    let out = padgrip()
        .args([
            "grip-force",
            "--mass",
            "0.2",
            "--com-offset",
            "0.02,0,0.01",
            "--cop",
            "0.004,0.001",
        ])
        .args([
            "--tilt-deg",
            "20",
            "--safety",
            "1.3",
            "--mu-margin",
            "0.1",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format"], "padgrip.grip-force/1");
    let req = &v["requirement"];
    let exact = req["squeeze"]["exact"].as_f64().unwrap();
    let pads = req["pads"].as_array().unwrap();
    let need: f64 = pads
        .iter()
        .map(|p| p["normal_force"]["exact"].as_f64().unwrap() - p["normal_share"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!((exact - need).abs() < 1e-12);
    assert!((req["mu_effective"].as_f64().unwrap() - 0.72).abs() < 1e-12);
    // Edge contact cannot hold a moment: infinite, serialised as null.
    assert!(req["squeeze"]["edge"].is_null());
}

#[test]
fn grip_force_bad_input_exits_2() {
    for (args, needle) in [
        (vec!["--mass", "-1"], "mass"),
        (vec!["--mass", "0.2", "--cop", "0.03,0"], "pads[0].cop"),
        (
            vec!["--mass", "0.2", "--cop-right", "0,-0.04"],
            "pads[1].cop",
        ),
        (vec!["--mass", "0.2", "--mu", "0"], "mu"),
        (vec!["--mass", "0.2", "--radius", "0"], "radius"),
        (vec!["--mass", "0.2", "--com-offset", "1,2"], "--com-offset"),
        (vec!["--mass", "0.2", "--gap", "0"], "--gap"),
        (vec!["--mass", "0.2", "--safety", "0.5"], "safety_factor"),
        (vec!["--mass", "NaN"], "mass"),
    ] {
        let out = padgrip().arg("grip-force").args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
