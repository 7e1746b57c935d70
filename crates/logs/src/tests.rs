//! Malformed logs, written small into a temporary folder: each is a typed error naming the file
//! and the field.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{detect, franka_gaz2019, kuka_flobaroid, load_any, npy, LogError, LogFormat};

/// A fresh temporary folder for one test.
fn tempdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-logs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A Franka folder of `len` samples: stamps 1 ms apart, q = 0.1 j, qd = 0.01 k, tau = j.
fn franka_folder(name: &str, len: usize) -> PathBuf {
    let dir = tempdir(name);
    let lines = |f: &dyn Fn(usize, usize) -> f64| -> String {
        (0..len)
            .flat_map(|k| (0..7).map(move |j| (k, j)))
            .map(|(k, j)| format!("{}\n", f(k, j)))
            .collect()
    };
    let t: String = (0..len).map(|k| format!("{}\n", k as f64 * 1e-3)).collect();
    std::fs::write(dir.join("exciting_traj_time.txt"), t).unwrap();
    std::fs::write(
        dir.join("exciting_traj_positions.txt"),
        lines(&|_, j| 0.1 * j as f64),
    )
    .unwrap();
    std::fs::write(
        dir.join("exciting_traj_velocity.txt"),
        lines(&|k, _| 0.01 * k as f64),
    )
    .unwrap();
    std::fs::write(
        dir.join("exciting_traj_torques.txt"),
        lines(&|_, j| j as f64),
    )
    .unwrap();
    dir
}

/// Replaces line `line` (1-based) of `file` with `text`.
fn replace_line(file: &Path, line: usize, text: &str) {
    let body = std::fs::read_to_string(file).unwrap();
    let mut lines: Vec<String> = body.lines().map(String::from).collect();
    lines[line - 1] = text.to_string();
    std::fs::write(file, lines.join("\n") + "\n").unwrap();
}

#[test]
fn a_franka_folder_reads_with_names_and_a_derivative_of_qd() {
    let dir = franka_folder("good", 100);
    let d = franka_gaz2019(&dir).unwrap();
    assert_eq!((d.len(), d.dof()), (100, 7));
    assert_eq!(d.joint_names().unwrap()[3], "panda_joint4");
    assert_eq!(d.q_row(5)[2], 0.2);
    // qd = 10 t rad/s: q̈ = 10 rad/s² everywhere, the ends included.
    assert!(d.qdd().unwrap().iter().all(|a| (a - 10.0).abs() < 1e-6));
    assert_eq!(detect(&dir).unwrap(), LogFormat::FrankaGaz2019);
    assert_eq!(load_any(&dir).unwrap(), d);
}

#[test]
fn franka_faults_name_the_file_and_the_field() {
    let dir = franka_folder("missing", 10);
    std::fs::remove_file(dir.join("exciting_traj_torques.txt")).unwrap();
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(matches!(err, LogError::Input(_)), "{err}");
    assert!(
        err.to_string().contains("exciting_traj_torques.txt"),
        "{err}"
    );

    let dir = franka_folder("count", 10);
    let f = dir.join("exciting_traj_positions.txt");
    let body = std::fs::read_to_string(&f).unwrap();
    std::fs::write(&f, body.lines().skip(1).collect::<Vec<_>>().join("\n")).unwrap();
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(
        matches!(&err, LogError::Count { field, expected: 70, actual: 69, .. } if field == "positions"),
        "{err}"
    );
    assert!(
        err.to_string().contains("exciting_traj_positions.txt"),
        "{err}"
    );

    let dir = franka_folder("nan", 10);
    // Sample 2, joint 4: line 2 * 7 + 4.
    replace_line(&dir.join("exciting_traj_velocity.txt"), 18, "NaN");
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(
        matches!(&err, LogError::NonFinite { field, sample: 2, joint: 4, .. } if field == "velocities"),
        "{err}"
    );
    assert!(
        err.to_string().contains("exciting_traj_velocity.txt"),
        "{err}"
    );

    let dir = franka_folder("word", 10);
    replace_line(&dir.join("exciting_traj_torques.txt"), 3, "1.0e");
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(
        matches!(&err, LogError::Number { field, line: 3, .. } if field == "torques"),
        "{err}"
    );

    let dir = franka_folder("time", 10);
    replace_line(&dir.join("exciting_traj_time.txt"), 6, "0.003");
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(
        matches!(&err, LogError::TimeNotIncreasing { sample: 5, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("exciting_traj_time.txt"), "{err}");

    let dir = franka_folder("range", 10);
    replace_line(&dir.join("exciting_traj_positions.txt"), 1, "5000");
    let err = franka_gaz2019(&dir).unwrap_err();
    assert!(matches!(&err, LogError::Dataset { .. }), "{err}");
    assert!(err.to_string().contains("q"), "{err}");

    let empty = tempdir("not-franka");
    let err = load_any(&empty).unwrap_err();
    assert!(matches!(&err, LogError::UnknownFormat { .. }), "{err}");
    let err = load_any(empty.join("nowhere.npz")).unwrap_err();
    assert!(matches!(&err, LogError::Input(_)), "{err}");
}

/// A column's value at (sample, joint).
type Column = Box<dyn Fn(usize, usize) -> f64>;

/// The arrays of a FloBaRoID archive of `len` samples (times from 1.4e9 s at 200 Hz).
fn kuka_arrays(len: usize) -> Vec<(String, Vec<u8>)> {
    let times: Vec<f64> = (0..len).map(|k| 1.4e9 + k as f64 * 0.005).collect();
    let rows = |f: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
        (0..len)
            .flat_map(|k| (0..7).map(move |j| (k, j)))
            .map(|(k, j)| f(k, j))
            .collect()
    };
    let mut out = vec![("times".to_string(), npy::write_f64(&[len], &times))];
    let constant = |v: f64| move |_: usize, _: usize| v;
    let columns: [(&str, Column); 5] = [
        ("positions", Box::new(|_, j| 0.1 * j as f64)),
        ("velocities", Box::new(|k, _| 0.01 * k as f64)),
        ("accelerations", Box::new(constant(2.0))),
        ("torques", Box::new(|_, j| j as f64)),
        ("target_positions", Box::new(constant(0.0))),
    ];
    for (name, f) in &columns {
        out.push((name.to_string(), npy::write_f64(&[len, 7], &rows(f))));
    }
    out
}

/// Writes `arrays` as an `.npz` (stored or deflated members).
fn write_npz(path: &Path, arrays: &[(String, Vec<u8>)], deflate: bool) {
    let file = std::fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    let options = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, bytes) in arrays {
        zip.start_file(format!("{name}.npy"), options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

#[test]
fn a_flobaroid_archive_reads_stored_or_deflated() {
    let dir = tempdir("kuka-good");
    for deflate in [false, true] {
        let path = dir.join(format!("m_{deflate}.npz"));
        write_npz(&path, &kuka_arrays(50), deflate);
        let d = kuka_flobaroid(&path).unwrap();
        assert_eq!((d.len(), d.dof()), (50, 7));
        assert_eq!(d.t()[0], 0.0);
        assert!((d.t()[10] - 0.05).abs() < 1e-6);
        assert_eq!(d.qdd_row(3).unwrap(), &[2.0; 7]);
        assert_eq!(d.joint_names().unwrap()[0], "lwr_0_joint");
        assert_eq!(load_any(&path).unwrap(), d);
    }
}

#[test]
fn flobaroid_faults_name_the_file_and_the_array() {
    let dir = tempdir("kuka-bad");
    let check = |name: &str, arrays: Vec<(String, Vec<u8>)>, want: &dyn Fn(&LogError) -> bool| {
        let path = dir.join(format!("{name}.npz"));
        write_npz(&path, &arrays, false);
        let err = kuka_flobaroid(&path).unwrap_err();
        assert!(want(&err), "{name}: {err}");
        assert!(
            err.to_string().contains(&format!("{name}.npz")),
            "{name}: {err}"
        );
    };
    let without = |drop: &str| -> Vec<(String, Vec<u8>)> {
        kuka_arrays(20)
            .into_iter()
            .filter(|(n, _)| n != drop)
            .collect()
    };
    let with = |name: &str, bytes: Vec<u8>| -> Vec<(String, Vec<u8>)> {
        kuka_arrays(20)
            .into_iter()
            .map(|(n, b)| {
                if n == name {
                    (n, bytes.clone())
                } else {
                    (n, b)
                }
            })
            .collect()
    };
    check("no-torques", without("torques"), &|e| {
        matches!(e, LogError::MissingArray { array, present, .. }
            if array == "torques" && present.contains("accelerations"))
    });
    check(
        "int-positions",
        with("positions", npy::write_raw("<i8", &[20, 7], &[0; 8 * 140])),
        &|e| matches!(e, LogError::Npy { array, message, .. } if array == "positions" && message.contains("'<i8'")),
    );
    check(
        "short-velocities",
        with("velocities", npy::write_f64(&[19, 7], &[0.0; 133])),
        &|e| matches!(e, LogError::Npy { array, message, .. } if array == "velocities" && message.contains("expected [20, 7]")),
    );
    check(
        "six-joints",
        with("torques", npy::write_f64(&[20, 6], &[0.0; 120])),
        &|e| matches!(e, LogError::Npy { array, .. } if array == "torques"),
    );
    check(
        "cut-array",
        with(
            "accelerations",
            npy::write_f64(&[20, 7], &[0.0; 140])[..200].to_vec(),
        ),
        &|e| matches!(e, LogError::Npy { array, message, .. } if array == "accelerations" && message.contains("bytes of data")),
    );
    let mut nan = vec![0.0; 140];
    nan[3 * 7 + 5] = f64::NAN;
    check(
        "nan-torques",
        with("torques", npy::write_f64(&[20, 7], &nan)),
        &|e| matches!(e, LogError::NonFinite { field, sample: 3, joint: 6, .. } if field == "torques"),
    );
    let mut times: Vec<f64> = (0..20).map(|k| k as f64 * 0.005).collect();
    times[7] = times[6];
    check(
        "repeated-time",
        with("times", npy::write_f64(&[20], &times)),
        &|e| matches!(e, LogError::TimeNotIncreasing { field, sample: 7, .. } if field == "times"),
    );
    // Not a zip archive at all.
    let path = dir.join("text.npz");
    std::fs::write(&path, "t,q1\n").unwrap();
    let err = kuka_flobaroid(&path).unwrap_err();
    assert!(matches!(&err, LogError::Archive { .. }), "{err}");
    assert!(err.to_string().contains("text.npz"), "{err}");
    // Missing.
    let err = kuka_flobaroid(dir.join("absent.npz")).unwrap_err();
    assert!(matches!(&err, LogError::Input(_)), "{err}");
    assert!(err.to_string().contains("absent.npz"), "{err}");
}

#[test]
fn a_csv_goes_to_the_data_set_reader() {
    let dir = tempdir("csv");
    let path = dir.join("free.csv");
    std::fs::write(&path, "t,q1,qd1,tau1\n0,0.1,0,0.5\n0.001,0.1,0,0.5\n").unwrap();
    assert_eq!(detect(&path).unwrap(), LogFormat::Csv);
    assert_eq!(load_any(&path).unwrap().len(), 2);
    std::fs::write(&path, "t,q1,qd1,tau1\n0,0.1,0,x\n").unwrap();
    let err = load_any(&path).unwrap_err();
    assert!(matches!(&err, LogError::Dataset { .. }), "{err}");
    assert!(err.to_string().contains("free.csv"), "{err}");
}
