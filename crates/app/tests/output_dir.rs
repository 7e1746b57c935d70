//! An output folder belongs to the workflow that made it: re-running it reuses the folder,
//! another workflow or a foreign non-empty folder is refused. An output file is a regular file
//! or a new path, never an input.

use std::path::Path;

use tg_app::output::{check_out_file, claim_out_dir};

#[test]
fn a_folder_is_kept_to_its_command() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("claim-out-dir");
    let _ = std::fs::remove_dir_all(&dir);
    claim_out_dir(&dir, "demo").unwrap();
    claim_out_dir(&dir, "demo").unwrap();
    let e = claim_out_dir(&dir, "grasp").unwrap_err().to_string();
    assert!(e.contains("`demo` run"), "{e}");
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("x"), "x").unwrap();
    let e = claim_out_dir(&foreign, "demo").unwrap_err().to_string();
    assert!(e.contains("not empty"), "{e}");
    let file = dir.join("file");
    std::fs::write(&file, "x").unwrap();
    let e = claim_out_dir(&file, "demo").unwrap_err().to_string();
    assert!(e.contains("not a directory"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_file_is_a_regular_file_or_a_new_path_and_no_input() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("check-out-file");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let data = dir.join("data.csv");
    std::fs::write(&data, "t\n").unwrap();
    let role = "the training data given with --data";
    let inputs = [(data.as_path(), role)];
    let out = dir.join("model.safetensors");
    check_out_file(&out, "the model", &inputs).unwrap();
    std::fs::write(&out, "old").unwrap();
    check_out_file(&out, "the model", &inputs).unwrap();
    // The input itself, by another spelling of its path, and by a hard link.
    let link = dir.join("link.csv");
    std::fs::hard_link(&data, &link).unwrap();
    for same in [data.clone(), dir.join(".").join("data.csv"), link] {
        let e = check_out_file(&same, "the model", &inputs)
            .unwrap_err()
            .to_string();
        assert!(e.contains(same.to_str().unwrap()), "{e}");
        assert!(e.contains(role) && e.contains("overwrite"), "{e}");
    }
    // A FIFO (opening it to write would block), a device, a directory.
    let pipe = dir.join("pipe");
    let made = std::process::Command::new("mkfifo")
        .arg(&pipe)
        .status()
        .unwrap();
    assert!(made.success());
    for (bad, kind) in [
        (pipe.as_path(), "a FIFO"),
        (Path::new("/dev/null"), "a character device"),
        (dir.as_path(), "a directory"),
    ] {
        let e = check_out_file(bad, "the model", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains(bad.to_str().unwrap()) && e.contains(kind), "{e}");
    }
    // An output folder that exists as a FIFO says so.
    let e = claim_out_dir(&pipe, "estimate").unwrap_err().to_string();
    assert!(e.contains("a FIFO, not a directory"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
