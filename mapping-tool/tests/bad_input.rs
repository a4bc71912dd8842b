//! Every file argument of every subcommand, given a missing path, an empty file, random bytes,
//! a truncated file and a file of the wrong kind; every output in a directory that does not
//! exist; numbers out of range. Each must fail with exit status 1 or 2 and one error line that
//! names the path and its cause — no panic, no backtrace even with `RUST_BACKTRACE=1`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

fn lodestone() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lodestone"))
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

fn run_ok(args: &[OsString]) {
    let out = lodestone().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// Valid inputs of each kind, and bad versions of them, in a temporary directory.
struct Files {
    dir: tempfile::TempDir,
    log: PathBuf,
    estimates: PathBuf,
    bundle: PathBuf,
    plan: PathBuf,
    config: PathBuf,
    floor: PathBuf,
}

impl Files {
    fn new() -> Files {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let plan = d.join("plan.geojson");
        lodestone_core::geojson::write_floorplan(&plan, &lodestone_core::sim::office::office_plan()).unwrap();
        let log = d.join("walk.mcap");
        std::fs::copy(repo("fixtures/sim/office-hand-20s.mcap"), &log).unwrap();
        let bundle = d.join("floor.lsmap");
        run_ok(&os(&["map", "build", "--floorplan"], &[&plan], &["--out"], &[&bundle, &log]));
        let estimates = d.join("estimates.mcap");
        run_ok(&os(&["locate", "--map"], &[&bundle], &["--log"], &[&log, Path::new("--out"), &estimates]));
        let config = d.join("localizer.json");
        std::fs::write(&config, r#"{"particles": 500}"#).unwrap();
        Files { dir, log, estimates, bundle, plan, config, floor: repo("fixtures/ilc-mini/site0/F0") }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// A file holding `bytes`.
    fn with(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    /// The bad versions of the valid input `good` of `kind`, each with the cause its error names.
    fn bad(&self, good: &Path, kind: Kind) -> Vec<(String, PathBuf, &'static str)> {
        let name = good.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(good).unwrap();
        let wrong = match kind {
            Kind::Bundle => &self.log,
            Kind::Log | Kind::Estimates => &self.bundle,
            Kind::Plan | Kind::Config => &self.log,
        };
        let (random, truncated, wrong_kind) = match kind {
            Kind::Log | Kind::Estimates => ("not an MCAP log", "truncated", "it is a Lodestone map bundle"),
            Kind::Bundle => ("not a Lodestone map bundle", "truncated", "it is an MCAP log"),
            Kind::Plan => ("not a GeoJSON floor plan", "not valid JSON", "it is an MCAP log"),
            Kind::Config => ("not a localizer configuration", "EOF while parsing", "it is an MCAP log"),
        };
        let mut v = vec![
            ("missing".into(), self.path(&format!("missing-{name}")), "no such file or directory"),
            ("empty".into(), self.with(&format!("empty-{name}"), b""), "empty file"),
            ("random bytes".into(), self.with(&format!("random-{name}"), &noise(4096)), random),
            (
                "truncated".into(),
                self.with(&format!("truncated-{name}"), &bytes[..bytes.len() / 2]),
                truncated,
            ),
            ("directory".into(), self.dir.path().to_path_buf(), "is a directory"),
            (format!("wrong kind ({})", wrong.display()), wrong.clone(), wrong_kind),
        ];
        // A sensor log where estimates belong, and the other way round.
        match kind {
            Kind::Estimates => v.push(("a sensor log".into(), self.log.clone(), "it is a sensor log")),
            Kind::Log => v.push(("an estimate log".into(), self.estimates.clone(), "it is an estimate log")),
            _ => {}
        }
        v
    }
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Log,
    Estimates,
    Bundle,
    Plan,
    Config,
}

/// Deterministic pseudo-random bytes (xorshift).
fn noise(n: usize) -> Vec<u8> {
    let mut x = 0x9e37_79b9_7f4a_7c15_u64;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 56) as u8
        })
        .collect()
}

/// Arguments from alternating runs of words and paths.
fn os(a: &[&str], p: &[&Path], b: &[&str], q: &[&Path]) -> Vec<OsString> {
    let mut v: Vec<OsString> = a.iter().map(OsString::from).collect();
    v.extend(p.iter().map(|p| p.as_os_str().to_owned()));
    v.extend(b.iter().map(OsString::from));
    v.extend(q.iter().map(|p| p.as_os_str().to_owned()));
    v
}

/// One row: arguments, the text the error must name (a path or an option) and its cause.
struct Row {
    what: String,
    args: Vec<OsString>,
    names: String,
    cause: &'static str,
}

/// Rows for every bad version of one argument: `make` builds the command line around it.
fn rows_for(
    rows: &mut Vec<Row>,
    f: &Files,
    what: &str,
    good: &Path,
    kind: Kind,
    make: &dyn Fn(&Path) -> Vec<OsString>,
) {
    for (label, path, cause) in f.bad(good, kind) {
        rows.push(Row {
            what: format!("{what}: {label}"),
            args: make(&path),
            names: path.display().to_string(),
            cause,
        });
    }
}

/// Rows for an output file in a directory that does not exist, and an output that is a directory.
fn output_rows(rows: &mut Vec<Row>, f: &Files, what: &str, make: &dyn Fn(&Path) -> Vec<OsString>) {
    let nowhere = f.path("no-such-dir/out");
    rows.push(Row {
        what: format!("{what}: in a missing directory"),
        args: make(&nowhere),
        names: nowhere.display().to_string(),
        cause: "does not exist",
    });
    let dir = f.dir.path().to_path_buf();
    rows.push(Row {
        what: format!("{what}: a directory"),
        args: make(&dir),
        names: dir.display().to_string(),
        cause: "is a directory",
    });
}

/// Rows for an output directory that is an existing file.
fn output_dir_rows(rows: &mut Vec<Row>, f: &Files, what: &str, make: &dyn Fn(&Path) -> Vec<OsString>) {
    let file = f.log.clone();
    rows.push(Row {
        what: format!("{what}: an existing file"),
        args: make(&file),
        names: file.display().to_string(),
        cause: "not a directory",
    });
}

/// Rows for a numeric option given values outside its range.
fn range_rows(
    rows: &mut Vec<Row>,
    what: &str,
    option: &str,
    values: &[&str],
    make: &dyn Fn(&str) -> Vec<OsString>,
) {
    for v in values {
        rows.push(Row {
            what: format!("{what} {option} {v}"),
            args: make(v),
            names: option.to_string(),
            cause: "must be",
        });
    }
}

fn table(f: &Files) -> Vec<Row> {
    let mut r = Vec::new();
    let (log, est, bundle, plan, cfg, floor) =
        (&f.log, &f.estimates, &f.bundle, &f.plan, &f.config, &f.floor);
    let out_mcap = f.path("out.mcap");
    let out_dir = f.path("out-dir");
    let out_map = f.path("out.lsmap");

    // demo
    output_dir_rows(&mut r, f, "demo --out", &|p| os(&["demo", "--out"], &[p], &[], &[]));
    // conveyor bench, humanoid bench (outputs are checked before the work starts)
    output_rows(&mut r, f, "conveyor bench --json", &|p| {
        os(&["conveyor", "bench", "--json"], &[p], &[], &[])
    });
    range_rows(&mut r, "conveyor bench", "--runs", &["0", "-3", "many"], &|v| {
        os(&["conveyor", "bench", "--runs", v], &[], &[], &[])
    });
    output_rows(&mut r, f, "humanoid bench --json", &|p| {
        os(&["humanoid", "bench", "--json"], &[p], &[], &[])
    });
    range_rows(&mut r, "humanoid bench", "--runs", &["0"], &|v| {
        os(&["humanoid", "bench", "--runs", v], &[], &[], &[])
    });

    // simulate
    let sim =
        |plan: &Path, out: &Path| os(&["simulate", "--plan"], &[plan], &["--seconds", "5", "--out"], &[out]);
    rows_for(&mut r, f, "simulate --plan", plan, Kind::Plan, &|p| sim(p, &out_mcap));
    output_rows(&mut r, f, "simulate --out", &|p| sim(plan, p));
    for (opt, values) in [
        ("--seconds", &["0", "-5", "nan", "inf", "1e9"][..]),
        ("--imu-hz", &["0", "-50", "nan"]),
        ("--wifi-interval-s", &["0", "-1"]),
    ] {
        range_rows(&mut r, "simulate", opt, values, &|v| {
            let seconds: &[&str] = if opt == "--seconds" { &[] } else { &["--seconds", "5"] };
            let mut a = os(&["simulate", "--plan", "office", opt, v], &[], seconds, &[]);
            a.extend(os(&["--out"], &[&out_mcap], &[], &[]));
            a
        });
    }

    // import ilc
    let import = |floor: &Path, out: &Path| os(&["import", "ilc"], &[floor], &["--out"], &[out]);
    let missing_floor = f.path("no-such-floor");
    r.push(Row {
        what: "import ilc: missing floor".into(),
        args: import(&missing_floor, &out_dir),
        names: missing_floor.display().to_string(),
        cause: "no such directory",
    });
    r.push(Row {
        what: "import ilc: a file as the floor".into(),
        args: import(log, &out_dir),
        names: log.display().to_string(),
        cause: "not a directory",
    });
    let empty_floor = f.path("empty-floor");
    std::fs::create_dir_all(&empty_floor).unwrap();
    r.push(Row {
        what: "import ilc: empty floor directory".into(),
        args: import(&empty_floor, &out_dir),
        names: empty_floor.join("floor_info.json").display().to_string(),
        cause: "No such file",
    });
    // A floor whose files are damaged, one at a time.
    for (file, bytes, cause) in [
        ("floor_info.json", noise(512), "not valid JSON"),
        ("geojson_map.json", b"{\"type\": \"FeatureCollection\", \"feat".to_vec(), "not valid JSON"),
        ("path_data_files/mini_a.txt", noise(2048), "mini_a.txt"),
    ] {
        let broken = f.path(&format!("broken-{}", file.replace('/', "-")));
        copy_dir(floor, &broken);
        std::fs::write(broken.join(file), bytes).unwrap();
        r.push(Row {
            what: format!("import ilc: {file} damaged"),
            args: import(&broken, &f.path("broken-out")),
            names: broken.join(file).display().to_string(),
            cause,
        });
        // eval-floor reads the same floor directory.
        r.push(Row {
            what: format!("eval-floor: {file} damaged"),
            args: os(&["eval-floor"], &[&broken], &[], &[]),
            names: broken.join(file).display().to_string(),
            cause,
        });
    }
    output_dir_rows(&mut r, f, "import ilc --out", &|p| import(floor, p));

    // log repair
    let repair = |log: &Path, out: &Path| os(&["log", "repair"], &[log], &["--out"], &[out]);
    for (what, path, cause) in f.bad(log, Kind::Log) {
        // Repair exists for truncated logs and takes any log of ours.
        if what == "truncated" || what == "an estimate log" {
            continue;
        }
        let names = path.display().to_string();
        r.push(Row { what: format!("log repair: {what}"), args: repair(&path, &out_mcap), names, cause });
    }
    let header_only = f.with("header-cut.mcap", &std::fs::read(log).unwrap()[..12]);
    r.push(Row {
        what: "log repair: cut inside the header".into(),
        args: repair(&header_only, &out_mcap),
        names: header_only.display().to_string(),
        cause: "nothing readable",
    });
    output_rows(&mut r, f, "log repair --out", &|p| repair(log, p));
    output_rows(&mut r, f, "log repair --json", &|p| {
        let mut a = repair(log, &out_mcap);
        a.extend(os(&["--json"], &[p], &[], &[]));
        a
    });

    // locate
    let locate = |map: &Path, lg: &Path, out: &Path, extra: &[OsString]| {
        let mut a = os(&["locate", "--map"], &[map], &["--log"], &[lg, Path::new("--out"), out]);
        a.extend_from_slice(extra);
        a
    };
    rows_for(&mut r, f, "locate --map", bundle, Kind::Bundle, &|p| locate(p, log, &out_mcap, &[]));
    rows_for(&mut r, f, "locate --log", log, Kind::Log, &|p| locate(bundle, p, &out_mcap, &[]));
    rows_for(&mut r, f, "locate --config", cfg, Kind::Config, &|p| {
        locate(bundle, log, &out_mcap, &os(&["--config"], &[p], &[], &[]))
    });
    output_rows(&mut r, f, "locate --out", &|p| locate(bundle, log, p, &[]));
    output_rows(&mut r, f, "locate --json", &|p| {
        locate(bundle, log, &out_mcap, &os(&["--json"], &[p], &[], &[]))
    });
    range_rows(&mut r, "locate", "--particles", &["0", "-1", "2000000"], &|v| {
        locate(bundle, log, &out_mcap, &os(&["--particles", v], &[], &[], &[]))
    });
    let unknown = f.with("unknown-field.json", br#"{"particels": 500}"#);
    r.push(Row {
        what: "locate --config: unknown field".into(),
        args: locate(bundle, log, &out_mcap, &os(&["--config"], &[&unknown], &[], &[])),
        names: unknown.display().to_string(),
        cause: "unknown field `particels`",
    });

    // map build
    let build = |plan: &Path, out: &Path, surveys: &[&Path]| {
        os(&["map", "build", "--floorplan"], &[plan], &["--out"], &[&[out][..], surveys].concat())
    };
    rows_for(&mut r, f, "map build --floorplan", plan, Kind::Plan, &|p| build(p, &out_map, &[log]));
    rows_for(&mut r, f, "map build SURVEY", log, Kind::Log, &|p| build(plan, &out_map, &[log, p]));
    output_rows(&mut r, f, "map build --out", &|p| build(plan, p, &[log]));
    output_rows(&mut r, f, "map build --json", &|p| {
        let mut a = build(plan, &out_map, &[log]);
        a.extend(os(&["--json"], &[p], &[], &[]));
        a
    });
    range_rows(&mut r, "map build", "--min-observations", &["0"], &|v| {
        let mut a = build(plan, &out_map, &[log]);
        a.extend(os(&["--min-observations", v], &[], &[], &[]));
        a
    });
    range_rows(&mut r, "map build", "--threads", &["0"], &|v| {
        let mut a = build(plan, &out_map, &[log]);
        a.extend(os(&["--threads", v], &[], &[], &[]));
        a
    });

    // map build --venue, map venue
    let empty_venue = f.path("empty-venue");
    std::fs::create_dir_all(&empty_venue).unwrap();
    let build_venue = |dir: &Path| os(&["map", "build", "--venue"], &[dir], &["--out"], &[&out_map]);
    let venue_folders = [
        ("missing folder", missing_floor.clone(), "no such directory"),
        ("a file as the folder", log.to_path_buf(), "not a directory"),
        ("a folder without floors", empty_venue.clone(), "holds no floor directory"),
    ];
    let folder_rows = |r: &mut Vec<Row>, what: &str, make: &dyn Fn(&Path) -> Vec<OsString>| {
        for (label, dir, cause) in &venue_folders {
            r.push(Row {
                what: format!("{what}: {label}"),
                args: make(dir),
                names: dir.display().to_string(),
                cause,
            });
        }
    };
    folder_rows(&mut r, "map build --venue", &build_venue);
    let assemble = |map: &Path, out: &Path| {
        let mut spec = OsString::from("0:Ground=");
        spec.push(map.as_os_str());
        let mut a = os(&["map", "venue", "--out"], &[out], &[], &[]);
        a.push(spec);
        a
    };
    rows_for(&mut r, f, "map venue FLOOR", bundle, Kind::Bundle, &|p| assemble(p, &out_map));
    output_rows(&mut r, f, "map venue --out", &|p| assemble(bundle, p));

    // map plot
    rows_for(&mut r, f, "map plot BUNDLE", bundle, Kind::Bundle, &|p| {
        os(&["map", "plot"], &[p], &["--out"], &[&out_dir])
    });
    output_dir_rows(&mut r, f, "map plot --out", &|p| os(&["map", "plot"], &[bundle], &["--out"], &[p]));

    // map eval
    rows_for(&mut r, f, "map eval BUNDLE", bundle, Kind::Bundle, &|p| {
        os(&["map", "eval"], &[p, log], &[], &[])
    });
    rows_for(&mut r, f, "map eval TEST", log, Kind::Log, &|p| os(&["map", "eval"], &[bundle, p], &[], &[]));
    rows_for(&mut r, f, "map eval --surveys", log, Kind::Log, &|p| {
        os(&["map", "eval"], &[bundle, log], &["--surveys"], &[p])
    });
    output_rows(&mut r, f, "map eval --json", &|p| os(&["map", "eval"], &[bundle, log], &["--json"], &[p]));

    // eval
    let eval = |lg: &Path, e: &Path| os(&["eval", "--log"], &[lg], &["--estimates"], &[e]);
    rows_for(&mut r, f, "eval --log", log, Kind::Log, &|p| eval(p, est));
    rows_for(&mut r, f, "eval --estimates", est, Kind::Estimates, &|p| eval(log, p));
    output_rows(&mut r, f, "eval --json", &|p| {
        let mut a = eval(log, est);
        a.extend(os(&["--json"], &[p], &[], &[]));
        a
    });

    // eval-floor
    let eval_floor = |floor: &Path, extra: &[OsString]| {
        let mut a = os(&["eval-floor"], &[floor], &[], &[]);
        a.extend_from_slice(extra);
        a
    };
    r.push(Row {
        what: "eval-floor: missing floor".into(),
        args: eval_floor(&missing_floor, &[]),
        names: missing_floor.display().to_string(),
        cause: "no such directory",
    });
    r.push(Row {
        what: "eval-floor: a file as the floor".into(),
        args: eval_floor(log, &[]),
        names: log.display().to_string(),
        cause: "not a directory",
    });
    let eval_venue =
        |dir: &Path| os(&["eval-floor", "--venue"], &[dir], &["--floor", "unknown", "--method", "pf"], &[]);
    folder_rows(&mut r, "eval-floor --venue", &eval_venue);
    rows_for(&mut r, f, "eval-floor --config", cfg, Kind::Config, &|p| {
        eval_floor(floor, &os(&["--config"], &[p], &[], &[]))
    });
    output_rows(&mut r, f, "eval-floor --json", &|p| eval_floor(floor, &os(&["--json"], &[p], &[], &[])));
    output_dir_rows(&mut r, f, "eval-floor --plots", &|p| {
        eval_floor(floor, &os(&["--plots"], &[p], &[], &[]))
    });
    for (opt, values) in
        [("--test-every", &["0", "1"][..]), ("--particles", &["0"]), ("--threads", &["0", "-2"])]
    {
        range_rows(&mut r, "eval-floor", opt, values, &|v| eval_floor(floor, &os(&[opt, v], &[], &[], &[])));
    }
    r
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn every_bad_input_fails_with_one_message_naming_the_file() {
    let f = Files::new();
    let rows = table(&f);
    let mut failures = Vec::new();
    for row in &rows {
        let out = lodestone().args(&row.args).env("RUST_BACKTRACE", "1").output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
        let problem = if out.status.success() {
            Some("exit status 0".to_string())
        } else if !matches!(out.status.code(), Some(1 | 2)) {
            Some(format!("exit status {:?} (a panic or a signal)", out.status.code()))
        } else if errors.len() != 1 {
            Some(format!("{} error lines", errors.len()))
        } else if !errors[0].contains(&row.names) {
            Some(format!("the message does not name {}", row.names))
        } else if !errors[0].contains(row.cause) {
            Some(format!("the message does not say {:?}", row.cause))
        } else if stderr.contains("backtrace") || stderr.contains("panicked") {
            Some("a backtrace or a panic".to_string())
        } else if repeats_a_cause(errors[0]) {
            Some("a cause is printed twice".to_string())
        } else {
            None
        };
        if let Some(p) = problem {
            failures.push(format!("{}: {p}\n    {}", row.what, stderr.trim().replace('\n', "\n    ")));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rows failed:\n{}",
        failures.len(),
        rows.len(),
        failures.join("\n")
    );
    assert!(rows.len() > 120, "the table shrank to {} rows", rows.len());
    eprintln!("{} bad-input rows, each refused with one message naming its file", rows.len());
}

/// Whether one of the message's `: `-separated parts comes twice.
fn repeats_a_cause(msg: &str) -> bool {
    let parts: Vec<&str> = msg.split(": ").map(str::trim).filter(|p| p.len() > 8).collect();
    parts.iter().enumerate().any(|(i, p)| parts[i + 1..].contains(p))
}

#[test]
fn the_repeat_check_sees_a_doubled_cause() {
    assert!(repeats_a_cause("error: x.json: No such file or directory: No such file or directory"));
    assert!(!repeats_a_cause("error: x.json: no such file or directory"));
}

/// `lodestone ARGS` in a child process limited to 600 MB of address space (a constrained
/// phone's budget), so that an allocation a small input should never cause aborts it here
/// even on a machine that overcommits.
fn limited(args: &[OsString]) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 600000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_lodestone"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_hostile_log_is_an_error_under_a_memory_limit_and_valid_files_still_work() {
    let f = Files::new();
    // 42 bytes whose header record declares a 2.3 GB string.
    let hostile = repo("fuzz/regressions/mcap_log/oom-header-string-length-2.3gb.mcap");
    let out = f.path("out.mcap");
    for args in [
        os(&["log", "repair"], &[&hostile], &["--out"], &[&out]),
        os(&["locate", "--map"], &[&f.bundle], &["--log"], &[&hostile, Path::new("--out"), &out]),
        os(&["map", "build", "--floorplan"], &[&f.plan], &["--out"], &[&f.path("x.lsmap"), &hostile]),
        os(&["eval", "--log"], &[&hostile], &["--estimates"], &[&f.estimates]),
    ] {
        let o = limited(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains(&*hostile.to_string_lossy()), "{stderr}");
    }
    for args in [
        os(&["log", "repair"], &[&f.log], &["--out"], &[&out]),
        os(&["locate", "--map"], &[&f.bundle], &["--log"], &[&f.log, Path::new("--out"), &out]),
        os(&["map", "build", "--floorplan"], &[&f.plan], &["--out"], &[&f.path("y.lsmap"), &f.log]),
        os(&["map", "plot"], &[&f.bundle], &["--out"], &[&f.path("plots")]),
        os(&["simulate", "--plan"], &[&f.plan], &["--seconds", "10", "--out"], &[&f.path("sim.mcap")]),
        os(&["import", "ilc"], &[&f.floor], &["--out"], &[&f.path("imported")]),
        os(&["eval-floor"], &[&f.floor], &[], &[]),
    ] {
        let o = limited(&args);
        assert!(o.status.success(), "{args:?} under the limit: {}", String::from_utf8_lossy(&o.stderr));
    }
}
