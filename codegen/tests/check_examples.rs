//! `rotorgen check --json` on every example spec, against an independent computation written here:
//! the spec read with plain `toml` (not rotorgen's parser), `B` built from the conventions by hand,
//! and the authority linear programmes solved by enumerating the vertices of the feasible polytope
//! (not by clarabel).

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{DMatrix, DVector};
use serde_json::Value as Json;
use toml::Value as Toml;

struct HandRotor {
    position: [f64; 3],
    axis: [f64; 3],
    spin: f64,
    ct: f64,
    cm: f64,
    omega_min: f64,
    omega_max: f64,
}

struct HandFrame {
    name: String,
    weight: f64,
    rotors: Vec<HandRotor>,
}

fn num(v: &Toml) -> f64 {
    match v {
        Toml::Float(x) => *x,
        Toml::Integer(i) => *i as f64,
        other => panic!("not a number: {other:?}"),
    }
}

fn vec3(v: &Toml) -> [f64; 3] {
    let a = v.as_array().expect("array");
    [num(&a[0]), num(&a[1]), num(&a[2])]
}

fn param(own: Option<&Toml>, defaults: Option<&Toml>, key: &str) -> f64 {
    own.and_then(|t| t.get(key))
        .or_else(|| defaults.and_then(|t| t.get(key)))
        .map(num)
        .unwrap_or_else(|| panic!("no {key}"))
}

fn spin_sign(s: &str) -> f64 {
    match s {
        "ccw" => 1.0,
        "cw" => -1.0,
        other => panic!("spin {other}"),
    }
}

fn read_frame(path: &Path) -> HandFrame {
    let doc: Toml = toml::from_str(&std::fs::read_to_string(path).expect("read")).expect("toml");
    let body = &doc["body"];
    let gravity = body.get("gravity").map_or(9.80665, num);
    let defaults = doc.get("rotor_defaults");
    let mut rotors = Vec::new();
    if let Some(layout) = doc.get("layout") {
        let count = layout["count"].as_integer().expect("count") as usize;
        let radius = num(&layout["radius"]);
        let first = layout.get("first_angle_deg").map_or(0.0, num);
        let z = layout.get("z").map_or(0.0, num);
        for i in 0..count {
            let phi = (first + 360.0 * i as f64 / count as f64).to_radians();
            let spin = match &layout["spin"] {
                Toml::String(s) if s == "alternating" => {
                    if i % 2 == 0 {
                        1.0
                    } else {
                        -1.0
                    }
                }
                Toml::Array(list) => spin_sign(list[i].as_str().expect("spin")),
                other => panic!("spin {other:?}"),
            };
            rotors.push(HandRotor {
                position: [radius * phi.cos(), radius * phi.sin(), z],
                axis: [0.0, 0.0, -1.0],
                spin,
                ct: param(None, defaults, "ct"),
                cm: param(None, defaults, "cm"),
                omega_min: param(None, defaults, "omega_min"),
                omega_max: param(None, defaults, "omega_max"),
            });
        }
    }
    for r in doc
        .get("rotor")
        .and_then(Toml::as_array)
        .into_iter()
        .flatten()
    {
        let axis = r.get("axis").map_or([0.0, 0.0, -1.0], vec3);
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        rotors.push(HandRotor {
            position: vec3(&r["position"]),
            axis: [axis[0] / norm, axis[1] / norm, axis[2] / norm],
            spin: spin_sign(r["spin"].as_str().expect("spin")),
            ct: param(Some(r), defaults, "ct"),
            cm: param(Some(r), defaults, "cm"),
            omega_min: param(Some(r), defaults, "omega_min"),
            omega_max: param(Some(r), defaults, "omega_max"),
        });
    }
    HandFrame {
        name: doc["name"].as_str().expect("name").to_string(),
        weight: num(&body["mass"]) * gravity,
        rotors,
    }
}

/// `F = ct a`, `M = r x F - s cm a`, component by component.
fn hand_effectiveness(frame: &HandFrame) -> DMatrix<f64> {
    let mut b = DMatrix::zeros(6, frame.rotors.len());
    for (i, r) in frame.rotors.iter().enumerate() {
        let [x, y, z] = r.position;
        let [ax, ay, az] = r.axis;
        let (fx, fy, fz) = (r.ct * ax, r.ct * ay, r.ct * az);
        let k = r.spin * r.cm;
        b[(0, i)] = fx;
        b[(1, i)] = fy;
        b[(2, i)] = fz;
        b[(3, i)] = y * fz - z * fy - k * ax;
        b[(4, i)] = z * fx - x * fz - k * ay;
        b[(5, i)] = x * fy - y * fx - k * az;
    }
    b
}

fn normalised_rows(
    b: &DMatrix<f64>,
    rows: &[usize],
    rhs: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let norms: Vec<f64> = rows.iter().map(|&r| b.row(r).norm()).collect();
    let m = DMatrix::from_fn(rows.len(), b.ncols(), |i, j| b[(rows[i], j)] / norms[i]);
    let v = DVector::from_fn(rows.len(), |i, _| rhs[rows[i]] / norms[i]);
    (m, v)
}

fn numerical_rank(m: &DMatrix<f64>) -> usize {
    if m.nrows() == 0 || m.ncols() == 0 {
        return 0;
    }
    let sv = m.singular_values();
    let top = sv.max();
    sv.iter().filter(|s| **s > 1e-9 * top).count()
}

/// `[min, max]` of row `axis` of `b u` over `{u : lo <= u <= hi, (B u)_r = target_r for r != axis}`,
/// by visiting every vertex of that polytope; `None` when it is empty.
fn extreme_by_vertices(
    b: &DMatrix<f64>,
    lo: &[f64],
    hi: &[f64],
    target: &DVector<f64>,
    axis: usize,
) -> Option<[f64; 2]> {
    let n = b.ncols();
    let mut rows = Vec::new();
    for r in (0..6).filter(|&r| r != axis) {
        if b.row(r).amax() > 0.0 {
            rows.push(r);
        } else if target[r].abs() > 1e-12 {
            return None;
        }
    }
    let (e, rhs) = normalised_rows(b, &rows, target);
    let free: Vec<usize> = (0..n).filter(|&i| hi[i] > lo[i]).collect();
    let e_free = DMatrix::from_fn(e.nrows(), free.len(), |i, j| e[(i, free[j])]);
    let r = numerical_rank(&e_free);
    let at_bound = free.len().checked_sub(r)?;
    let mut best: Option<[f64; 2]> = None;
    for subset in 0u32..(1 << free.len()) {
        if subset.count_ones() as usize != at_bound {
            continue;
        }
        let bound_vars: Vec<usize> = (0..free.len()).filter(|k| subset & (1 << k) != 0).collect();
        let basis: Vec<usize> = (0..free.len()).filter(|k| subset & (1 << k) == 0).collect();
        let e_basis = DMatrix::from_fn(e.nrows(), basis.len(), |i, j| e[(i, free[basis[j]])]);
        if numerical_rank(&e_basis) < basis.len() {
            continue;
        }
        for sides in 0u32..(1 << at_bound) {
            let mut u: Vec<f64> = lo.to_vec();
            for (k, &var) in bound_vars.iter().enumerate() {
                let i = free[var];
                u[i] = if sides & (1 << k) != 0 { hi[i] } else { lo[i] };
            }
            let mut residual_rhs = rhs.clone();
            for (i, &ui) in u.iter().enumerate() {
                if !basis.iter().any(|&k| free[k] == i) {
                    residual_rhs -= e.column(i) * ui;
                }
            }
            let x = if basis.is_empty() {
                DVector::zeros(0)
            } else {
                let svd = e_basis.clone().svd(true, true);
                match svd.solve(&residual_rhs, 1e-12) {
                    Ok(x) => x,
                    Err(_) => continue,
                }
            };
            if (&e_basis * &x - &residual_rhs).norm() > 1e-9 * (1.0 + rhs.norm()) {
                continue;
            }
            let mut inside = true;
            for (j, &k) in basis.iter().enumerate() {
                let i = free[k];
                let slack = 1e-9 * hi[i];
                if x[j] < lo[i] - slack || x[j] > hi[i] + slack {
                    inside = false;
                }
                u[i] = x[j];
            }
            if !inside {
                continue;
            }
            let value: f64 = (0..n).map(|i| b[(axis, i)] * u[i]).sum();
            best = Some(match best {
                None => [value, value],
                Some([a, c]) => [a.min(value), c.max(value)],
            });
        }
    }
    best
}

fn authority(frame: &HandFrame, b: &DMatrix<f64>, stopped: Option<usize>) -> Option<[[f64; 2]; 3]> {
    let mut lo: Vec<f64> = frame.rotors.iter().map(|r| r.omega_min.powi(2)).collect();
    let mut hi: Vec<f64> = frame.rotors.iter().map(|r| r.omega_max.powi(2)).collect();
    if let Some(i) = stopped {
        lo[i] = 0.0;
        hi[i] = 0.0;
    }
    let mut target = DVector::zeros(6);
    target[2] = -frame.weight;
    let mut out = [[0.0; 2]; 3];
    for (k, axis) in [3, 4, 5].into_iter().enumerate() {
        out[k] = extreme_by_vertices(b, &lo, &hi, &target, axis)?;
    }
    Some(out)
}

fn json_authority(v: &Json) -> Option<[[f64; 2]; 3]> {
    if v.is_null() {
        return None;
    }
    let get = |k: &str| {
        let a = v[k].as_array().expect("range");
        [a[0].as_f64().expect("min"), a[1].as_f64().expect("max")]
    };
    Some([get("Mx"), get("My"), get("Mz")])
}

fn assert_authority_close(what: &str, got: Option<[[f64; 2]; 3]>, want: Option<[[f64; 2]; 3]>) {
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            for k in 0..3 {
                let scale = 1.0 + (w[k][1] - w[k][0]).abs();
                for side in 0..2 {
                    assert!(
                        (g[k][side] - w[k][side]).abs() <= 1e-6 * scale,
                        "{what}: axis {k} side {side}: rotorgen {} vs vertices {}",
                        g[k][side],
                        w[k][side]
                    );
                }
            }
        }
        (g, w) => panic!("{what}: rotorgen {g:?} vs vertices {w:?}"),
    }
}

fn controllable(a: Option<[[f64; 2]; 3]>, nominal: [[f64; 2]; 3]) -> bool {
    a.is_some_and(|a| {
        (0..3).all(|k| {
            let tol = 1e-6 * (nominal[k][1] - nominal[k][0]).abs();
            a[k][0] < -tol && a[k][1] > tol
        })
    })
}

fn specs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut specs: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("specs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    specs.sort();
    specs
}

fn check_json(spec: &Path) -> Json {
    let out = Command::new(env!("CARGO_BIN_EXE_rotorgen"))
        .args(["check", "--json"])
        .arg(spec)
        .output()
        .expect("run rotorgen");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}: {}",
        spec.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

#[test]
fn every_example_matches_the_independent_computation() {
    let specs = specs();
    assert!(
        specs.len() >= 8,
        "expected the 8 example airframes, found {}",
        specs.len()
    );
    for spec in specs {
        let what = spec.display().to_string();
        let frame = read_frame(&spec);
        let doc = check_json(&spec);
        let b = hand_effectiveness(&frame);
        let n = frame.rotors.len();

        assert_eq!(doc["name"], frame.name.as_str(), "{what}");
        assert_eq!(doc["rotor_count"].as_u64(), Some(n as u64), "{what}");
        let rows = doc["effectiveness"].as_array().expect("effectiveness");
        assert_eq!(rows.len(), 6, "{what}");
        let scale = b.amax();
        for (r, row) in rows.iter().enumerate() {
            let row = row.as_array().expect("row");
            assert_eq!(row.len(), n, "{what}");
            for (c, x) in row.iter().enumerate() {
                let x = x.as_f64().expect("number");
                assert!(
                    (x - b[(r, c)]).abs() <= 1e-12 * scale,
                    "{what}: B[{r}][{c}] = {x} vs {}",
                    b[(r, c)]
                );
            }
        }
        let all: Vec<usize> = (0..6).filter(|&r| b.row(r).amax() > 0.0).collect();
        let (bn, _) = normalised_rows(&b, &all, &DVector::zeros(6));
        assert_eq!(
            doc["rank"].as_u64(),
            Some(numerical_rank(&bn) as u64),
            "{what}"
        );

        // Hover: the minimum-norm solution of B u = hover wrench.
        let mut target = DVector::zeros(6);
        target[2] = -frame.weight;
        let (bn, vn) = normalised_rows(&b, &all, &target);
        let u_ref = bn.pseudo_inverse(1e-12).expect("pinv") * vn;
        let hover = &doc["hover"];
        let u: Vec<f64> = hover["u"]
            .as_array()
            .expect("u")
            .iter()
            .map(|x| x.as_f64().expect("u"))
            .collect();
        let omega: Vec<f64> = hover["omega"]
            .as_array()
            .expect("omega")
            .iter()
            .map(|x| x.as_f64().expect("w"))
            .collect();
        for i in 0..n {
            assert!(
                (u[i] - u_ref[i]).abs() <= 1e-9 * u_ref.amax(),
                "{what}: hover u[{i}]"
            );
            assert!(
                (omega[i] - u_ref[i].max(0.0).sqrt()).abs() <= 1e-6,
                "{what}: hover omega[{i}]"
            );
        }
        let within = (0..n).all(|i| {
            u_ref[i] >= frame.rotors[i].omega_min.powi(2)
                && u_ref[i] <= frame.rotors[i].omega_max.powi(2)
        });
        assert_eq!(hover["feasible"].as_bool(), Some(within), "{what}");
        let t_max: f64 = (0..n)
            .map(|i| -b[(2, i)] * frame.rotors[i].omega_max.powi(2))
            .sum();
        // Every example is balanced at full speed (no torque, no lateral force with every
        // rotor at omega_max), so the largest zero-torque thrust is that sum.
        for k in [0, 1, 3, 4, 5] {
            let (net, scale) = (0..n).fold((0.0f64, 0.0f64), |(net, scale), i| {
                let w = b[(k, i)] * frame.rotors[i].omega_max.powi(2);
                (net + w, scale + w.abs())
            });
            assert!(
                net.abs() <= 1e-6 * scale.max(1e-300),
                "{what}: row {k} at full speed {net}"
            );
        }
        let t2w = hover["thrust_to_weight"].as_f64().expect("t/w");
        assert!(
            (t2w - t_max / frame.weight).abs() < 1e-12 * t2w,
            "{what}: thrust_to_weight"
        );

        // Authority and failures, by vertex enumeration.
        let nominal = authority(&frame, &b, None).expect("examples hover");
        assert_authority_close(&what, json_authority(&doc["authority"]), Some(nominal));
        let failures = doc["failures"].as_array().expect("failures");
        assert_eq!(failures.len(), n, "{what}");
        for (i, f) in failures.iter().enumerate() {
            assert_eq!(f["rotor"].as_u64(), Some(i as u64 + 1), "{what}");
            let want = authority(&frame, &b, Some(i));
            let case = format!("{what}, rotor {} stopped", i + 1);
            assert_authority_close(&case, json_authority(&f["authority"]), want);
            assert_eq!(
                f["controllable"].as_bool(),
                Some(controllable(want, nominal)),
                "{case}"
            );
        }
    }
}

/// Facts about the example airframes that an engineer knows without computing anything.
#[test]
fn failure_tables_match_what_is_known_of_these_frames() {
    let controllable_count = |name: &str| -> usize {
        let doc = check_json(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{name}.toml")),
        );
        doc["failures"]
            .as_array()
            .expect("failures")
            .iter()
            .filter(|f| f["controllable"] == true)
            .count()
    };
    // A quadrotor cannot lose a rotor and keep yaw control at hover.
    assert_eq!(controllable_count("quad_x"), 0);
    assert_eq!(controllable_count("quad_plus"), 0);
    // Alternating hexacopters (PNPNPN) survive no single failure with full control; the PPNNPN
    // order survives some (Du, Quan, Cai: controllability of multirotor rotor failures).
    assert_eq!(controllable_count("hexa_x"), 0);
    let ppnnpn = controllable_count("hexa_x_ppnnpn");
    assert!(
        ppnnpn > 0 && ppnnpn < 6,
        "PPNNPN survives {ppnnpn} failures"
    );
    // A coaxial X8 loses one rotor of a pair and keeps everything.
    assert_eq!(controllable_count("coax_x8"), 8);
    // The tilted hexarotor is fully actuated.
    let tilted =
        check_json(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/tilted_hexa.toml"));
    assert_eq!(tilted["rank"], 6);
}

/// For a symmetric quad the authority is a closed formula: the pure-roll direction
/// `d = [-1, -1, 1, 1]` (X) leaves thrust, pitch and yaw unchanged, so
/// `Mx_max = 4 l sin(45 deg) ct min(u_max - u_hover, u_hover - u_min)`.
#[test]
fn quad_x_roll_authority_matches_the_closed_form() {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/quad_x.toml");
    let frame = read_frame(&spec);
    let doc = check_json(&spec);
    let r = &frame.rotors[0];
    let u_hover = frame.weight / (4.0 * r.ct);
    let t = (r.omega_max.powi(2) - u_hover).min(u_hover - r.omega_min.powi(2));
    let l = (r.position[0].powi(2) + r.position[1].powi(2)).sqrt();
    let mx_max = 4.0 * l * 45f64.to_radians().sin() * r.ct * t;
    let got = doc["authority"]["Mx"][1].as_f64().expect("Mx max");
    assert!((got - mx_max).abs() < 1e-6 * mx_max, "{got} vs {mx_max}");
    let got_min = doc["authority"]["Mx"][0].as_f64().expect("Mx min");
    assert!(
        (got_min + mx_max).abs() < 1e-6 * mx_max,
        "{got_min} vs {}",
        -mx_max
    );
}
