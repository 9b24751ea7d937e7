//! The sensing commands end to end: synth → calibrate → sense --replay.

use std::path::Path;

use crate::support::cli::padgrip;

fn synth_calibration(dir: &Path, seed: u64) -> std::path::PathBuf {
    let p = dir.join(format!("cal{seed}.csv"));
    padgrip()
        .args(["synth", "calibration", "-o"])
        .arg(&p)
        .args(["--seed", &seed.to_string()])
        .assert()
        .success();
    p
}

#[test]
fn synth_then_calibrate_prints_table_and_writes_files() {
    let d = crate::support::tempdir().unwrap();
    let csv = synth_calibration(d.path(), 1);
    let json = d.path().join("cal.json");
    let svg = d.path().join("cal.svg");
    let out = padgrip()
        .arg("calibrate")
        .arg(&csv)
        .arg("-o")
        .arg(&json)
        .arg("--plot")
        .arg(&svg)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains("CoP measured (mm)") && text.contains("CoP LOHO (mm)"),
        "{text}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("left")) && text.lines().any(|l| l.starts_with("right"))
    );
    let cal = padgrip::sensing::Calibration::load(&json).unwrap();
    assert_eq!(cal.left.cop_correction.terms, 3);
    let r = &cal.report["left"];
    assert!(
        r["cop_measured_mae_mm"].as_f64().unwrap() > r["cop_corrected_mae_mm"].as_f64().unwrap()
    );
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.starts_with("<svg") && svg_text.trim_end().ends_with("</svg>"));
    // Per pad: 57 (hole, weight) groups, each drawn as truth (filled),
    // measured and corrected (rings), and one legend sample per colour;
    // 3 load cells (black rings) + their legend sample.
    for (colour, per_pad) in [
        ("#999999", 57),
        ("#d62728", 57),
        ("#1f77b4", 57),
        ("#000000", 3),
    ] {
        let n = svg_text.matches(&format!("\"{colour}\"")).count();
        assert_eq!(
            n,
            2 * (per_pad + 1),
            "{colour}: {n} markers (+1 legend sample per pad)"
        );
    }
    // Deterministic: same seed, same bytes; same recording, same JSON.
    let csv2 = d.path().join("again.csv");
    padgrip()
        .args(["synth", "calibration", "--seed", "1", "-o"])
        .arg(&csv2)
        .assert()
        .success();
    assert_eq!(std::fs::read(&csv).unwrap(), std::fs::read(&csv2).unwrap());
    let json2 = d.path().join("cal2.json");
    padgrip()
        .arg("calibrate")
        .arg(&csv2)
        .arg("-o")
        .arg(&json2)
        .assert()
        .success();
    assert_eq!(
        std::fs::read(&json).unwrap(),
        std::fs::read(&json2).unwrap()
    );
}

/// Run calibrate on `text`; expect exit 2, a message containing every
/// needle, and no output file.
fn bad(text: &str, needles: &[&str]) {
    let d = crate::support::tempdir().unwrap();
    let csv = d.path().join("bad.csv");
    std::fs::write(&csv, text).unwrap();
    let json = d.path().join("out.json");
    let a = padgrip()
        .arg("calibrate")
        .arg(&csv)
        .arg("-o")
        .arg(&json)
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err:?}");
    }
    assert!(!json.exists(), "output written despite the error");
}

#[test]
fn bad_recordings_exit_2_naming_row_or_column() {
    let d = crate::support::tempdir().unwrap();
    let good = std::fs::read_to_string(synth_calibration(d.path(), 3)).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    // Missing column: drop count_2 everywhere.
    let dropped: String = lines
        .iter()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    bad(&dropped, &["missing column", "count_2"]);
    // NaN on line 250 in count_1.
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let mut f: Vec<&str> = v[249].split(',').collect();
    f[5] = "NaN";
    v[249] = f.join(",");
    bad(
        &(v.join("\n") + "\n"),
        &["line 250", "count_1", "not finite"],
    );
    // Unknown pad name on line 7.
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    v[6] = v[6].replacen("left", "middle", 1);
    bad(&(v.join("\n") + "\n"), &["line 7", "column pad", "middle"]);
    // A pad with fewer samples than parameters: right keeps 4 loaded rows.
    let mut kept = 0;
    let few: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| {
            if !l.starts_with("right,") || l.starts_with("right,0,") {
                return true;
            }
            kept += 1;
            kept <= 4
        })
        .collect();
    bad(
        &(few.join("\n") + "\n"),
        &["pad right", "4 loaded samples", "9 parameters"],
    );
    // All-zero load: every weight_kg of the left pad is 0.
    let zero: Vec<String> = lines
        .iter()
        .map(|l| match l.strip_prefix("left,") {
            Some(rest) => {
                let (_, tail) = rest.split_once(',').unwrap();
                format!("left,0,{tail}")
            }
            None => l.to_string(),
        })
        .collect();
    bad(&(zero.join("\n") + "\n"), &["pad left", "no loaded rows"]);
    // All-zero counts for one cell.
    let zc: Vec<String> = std::iter::once(lines[0].to_string())
        .chain(lines[1..].iter().map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f[4] = "0";
            f.join(",")
        }))
        .collect();
    bad(&(zc.join("\n") + "\n"), &["pad left", "count_0"]);
    // Not a number.
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    v[2] = v[2].replacen(",0,0,", ",zero,0,", 1);
    bad(&(v.join("\n") + "\n"), &["line 3", "weight_kg"]);
}

#[test]
fn replay_streams_calibrated_readings_and_logs_mcap() {
    let d = crate::support::tempdir().unwrap();
    let csv = synth_calibration(d.path(), 1);
    let json = d.path().join("cal.json");
    padgrip()
        .arg("calibrate")
        .arg(&csv)
        .arg("-o")
        .arg(&json)
        .assert()
        .success();
    let wire = d.path().join("run.bin");
    padgrip()
        .args(["synth", "wire", "--seed", "1", "--frames", "400", "-o"])
        .arg(&wire)
        .assert()
        .success();
    // Corrupt one frame and prepend garbage: the decoder must report both.
    let mut bytes = std::fs::read(&wire).unwrap();
    bytes[25 * 100 + 7] ^= 0xFF;
    let mut with_garbage = vec![0x00, 0xA5, 0x13, 0xA5, 0x5A, 0x01];
    with_garbage.extend_from_slice(&bytes);
    std::fs::write(&wire, &with_garbage).unwrap();
    let mcap_path = d.path().join("run.mcap");
    let a = padgrip()
        .args(["sense", "--replay"])
        .arg(&wire)
        .arg("--calibration")
        .arg(&json)
        .arg("--json")
        .arg("--log")
        .arg(&mcap_path)
        .assert()
        .success();
    let out = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    let err = String::from_utf8(a.get_output().stderr.clone()).unwrap();
    // CRC failures: the corrupted frame, and the false sync pair in the
    // garbage (A5 5A 01 + the first real frame's bytes). Skipped: 6 garbage
    // bytes + the 25 of the corrupted frame.
    assert!(
        err.contains("frames 399")
            && err.contains("crc failures 2")
            && err.contains("1 frames missing")
            && err.contains("skipped bytes 31"),
        "{err}"
    );
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 399);
    // After the 2 s ramp the squeeze is 3 N and the CoP circles at 5 mm
    // (synth wire: p = 5 mm (cos 0.5t, sin 0.5t), t = k / 85 s); the
    // calibration was fitted on the same sensors. Force: exact up to noise.
    // CoP: these points are not calibration holes, so the bound is the
    // issue's held-out target (1.3 mm) for the worst sample and the
    // in-sample target (1.0 mm) for the mean; measured 0.24 mm mean, 0.43 mm
    // worst (seed 1). The exact values are checked against the library
    // pipeline below.
    let mut errs = Vec::new();
    for r in rows.iter().filter(|r| r["t"].as_f64().unwrap() > 2.2) {
        let t = f64::from(u16::try_from(r["seq"].as_u64().unwrap()).unwrap()) / 85.0;
        let truth = (0.005 * (0.5 * t).cos(), 0.005 * (0.5 * t).sin());
        for pad in ["left", "right"] {
            let f = r[pad]["force"].as_f64().unwrap();
            assert!((f - 3.0).abs() < 0.02, "{pad} force {f}");
            let cop = r[pad]["cop"].as_array().unwrap();
            let (x, y) = (cop[0].as_f64().unwrap(), cop[1].as_f64().unwrap());
            errs.push((x - truth.0).hypot(y - truth.1));
        }
    }
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let worst = errs.iter().copied().fold(0.0, f64::max);
    assert!(
        mean < 0.001 && worst < 0.0013,
        "CoP error mean {mean} worst {worst}"
    );
    // The command's output is exactly the library pipeline's.
    let cal = padgrip::sensing::Calibration::load(&json).unwrap();
    let mut p = padgrip::sensing::pipeline::Pipeline::new(Some(cal), &Default::default());
    let mut k = 0;
    p.feed(&with_garbage, |o| {
        let r = o.readings.unwrap();
        for (j, pad) in ["left", "right"].into_iter().enumerate() {
            let row = &rows[k][pad];
            assert_eq!(row["force"].as_f64().unwrap(), r[j].force);
            match r[j].cop {
                Some(cop) => {
                    assert_eq!(row["cop"][0].as_f64().unwrap(), cop.x);
                    assert_eq!(row["cop"][1].as_f64().unwrap(), cop.y);
                }
                // At the start of the ramp the force is below threshold.
                None => assert!(row["cop"].is_null() && r[j].force < 0.2),
            }
        }
        k += 1;
    });
    assert_eq!(k, rows.len());
    // The MCAP log: two channels, one message per pad per output line.
    let bytes = std::fs::read(&mcap_path).unwrap();
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert!(v["force"].is_number());
        *topics.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(topics.get("/pads/left"), Some(&399));
    assert_eq!(topics.get("/pads/right"), Some(&399));
    // Human output: one line per pad per sample.
    let a = padgrip()
        .args(["sense", "--replay"])
        .arg(&wire)
        .args(["--max-frames", "5"])
        .assert()
        .success();
    let text = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    assert_eq!(text.lines().count(), 10, "{text}");
    assert!(text.lines().next().unwrap().starts_with("left"));
}

#[test]
fn sense_needs_a_source_and_a_valid_calibration() {
    padgrip().arg("sense").assert().code(2);
    let a = padgrip()
        .args(["sense", "--port", "/dev/padgrip-no-such-port"])
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("padgrip-no-such-port"));
    let d = crate::support::tempdir().unwrap();
    let bogus = d.path().join("c.json");
    std::fs::write(&bogus, "{\"format\": \"nope\"}").unwrap();
    let wire = d.path().join("w.bin");
    std::fs::write(&wire, b"").unwrap();
    let a = padgrip()
        .args(["sense", "--replay"])
        .arg(&wire)
        .arg("--calibration")
        .arg(&bogus)
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("calibration"));
}

#[test]
fn perfect_sensor_through_the_cli_reports_zero_error() {
    // `synth calibration --perfect` writes unrounded counts of a sensor with
    // no errors; the fitted calibration must reproduce the truth to 1e-9.
    let d = crate::support::tempdir().unwrap();
    let csv = d.path().join("perfect.csv");
    padgrip()
        .args(["synth", "calibration", "--perfect", "-o"])
        .arg(&csv)
        .assert()
        .success();
    let json = d.path().join("perfect.json");
    padgrip()
        .arg("calibrate")
        .arg(&csv)
        .arg("-o")
        .arg(&json)
        .assert()
        .success();
    let cal = padgrip::sensing::Calibration::load(&json).unwrap();
    for side in ["left", "right"] {
        let r = &cal.report[side];
        for k in [
            "cop_measured_mae_mm",
            "cop_corrected_mae_mm",
            "cop_loho_mae_mm",
        ] {
            assert!(r[k].as_f64().unwrap() < 1e-6, "{side} {k} = {}", r[k]); // mm, i.e. 1e-9 m
        }
        assert!(r["force_mae_n"].as_f64().unwrap() < 1e-9);
    }
    for c in &cal.left.cells {
        assert!((c.c * 110_000.0 - 1.0).abs() < 1e-9 && c.d.abs() < 1e-9);
    }
}

#[test]
fn synth_bias_kernel_is_selectable_and_checked() {
    let d = crate::support::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let err = padgrip()
        .args(["synth", "calibration", "--bias-kernel", "gaussian", "-o"])
        .arg(&out)
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let err = String::from_utf8(err).unwrap();
    assert!(
        err.contains("--bias-kernel") && err.contains("gaussian"),
        "{err}"
    );
    assert!(!out.exists());
    // The softmax kernel gives a different recording from the default.
    let soft = d.path().join("soft.csv");
    padgrip()
        .args([
            "synth",
            "calibration",
            "--samples",
            "1",
            "--bias-kernel",
            "softmax",
            "-o",
        ])
        .arg(&soft)
        .assert()
        .success();
    let clamped = d.path().join("clamped.csv");
    padgrip()
        .args(["synth", "calibration", "--samples", "1", "-o"])
        .arg(&clamped)
        .assert()
        .success();
    assert_ne!(
        std::fs::read(&soft).unwrap(),
        std::fs::read(&clamped).unwrap()
    );
}
