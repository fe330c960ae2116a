//! The host reference of the scripted sequence: runs it on the same generated crate built for
//! this machine, then compares with the words the M4 image printed (file given as argument).
//! f32 words must agree within 1e-5 relative (absolute below 1); integer words exactly.
//! With `--print` it only prints its own words.

mod sequence;

use std::io::Read as _;

struct Host(Vec<u32>);

impl sequence::Platform for Host {
    fn emit(&mut self, word: u32) {
        self.0.push(word);
    }
    fn begin(&mut self) {}
    fn end(&mut self) {}
    fn paint_stack(&mut self) {}
    fn stack_used(&mut self) -> u32 {
        0
    }
}

/// Which words are f32 bits: per step 2 N floats then 2 integers; per allocation N floats
/// then 2 integers.
fn kinds(n: usize, per_phase: usize) -> Vec<bool> {
    let mut k = vec![false, false];
    for _ in 0..2 * per_phase {
        k.extend(std::iter::repeat_n(true, 2 * n));
        k.extend([false, false]);
    }
    for _ in 0..per_phase {
        k.extend(std::iter::repeat_n(true, n));
        k.extend([false, false]);
    }
    // The estimator's IMU and fix phases: an integer (used, outcome), then the 13 floats of
    // the state.
    for _ in 0..2 * per_phase {
        k.push(false);
        k.extend(std::iter::repeat_n(true, 13));
    }
    // size_of::<Estimator>(), then the stack use.
    k.extend([false, false]);
    k
}

fn main() -> std::process::ExitCode {
    let mut host = Host(Vec::new());
    sequence::run(&mut host);
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--print") {
        for w in &host.0 {
            println!("{w:08x}");
        }
        return std::process::ExitCode::SUCCESS;
    }
    let Some(path) = args.get(1) else {
        eprintln!("usage: host M4_OUTPUT_FILE | --print");
        return std::process::ExitCode::from(2);
    };
    let mut text = String::new();
    if let Err(e) = std::fs::File::open(path).and_then(|mut f| f.read_to_string(&mut text)) {
        eprintln!("{path}: {e}");
        return std::process::ExitCode::from(2);
    }
    let m4: Vec<u32> = text
        .lines()
        .filter(|l| l.len() == 8 && l.chars().all(|c| c.is_ascii_hexdigit()))
        .filter_map(|l| u32::from_str_radix(l, 16).ok())
        .collect();
    let n = host.0.first().copied().unwrap_or(0) as usize;
    let kinds = kinds(n, sequence::CALLS_PER_PHASE as usize);
    if m4.len() != host.0.len() || kinds.len() != host.0.len() {
        eprintln!(
            "word count: M4 {} host {} expected {}",
            m4.len(),
            host.0.len(),
            kinds.len()
        );
        return std::process::ExitCode::FAILURE;
    }
    let (mut worst, mut bad, mut exact) = (0.0f64, 0usize, 0usize);
    // Word 1 is size_of::<Controller>(), the last but one size_of::<Estimator>() and the last
    // the M4 stack use: reported, not compared (usize fields differ between the targets).
    for (i, ((&a, &b), &is_float)) in m4.iter().zip(&host.0).zip(&kinds).enumerate() {
        if i == 1 || i + 2 >= kinds.len() {
            continue;
        }
        if a == b {
            exact += 1;
            continue;
        }
        if is_float {
            let (x, y) = (f64::from(f32::from_bits(a)), f64::from(f32::from_bits(b)));
            let rel = (x - y).abs() / x.abs().max(y.abs()).max(1.0);
            worst = worst.max(rel);
            if rel.is_nan() || rel > 1e-5 {
                bad += 1;
                eprintln!("word {i}: M4 {x} host {y} (relative {rel:e})");
            }
        } else {
            bad += 1;
            eprintln!("word {i}: M4 {a} host {b} (integers differ)");
        }
    }
    println!(
        "compared {} words: {exact} bit-identical, largest relative difference {worst:e}, {bad} \
         beyond tolerance; M4 Controller {} bytes, Estimator {} bytes, step stack {} bytes",
        kinds.len() - 3,
        m4[1],
        m4[kinds.len() - 2],
        m4[kinds.len() - 1]
    );
    if bad == 0 {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    }
}
