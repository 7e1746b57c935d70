//! An output folder belongs to the workflow that made it: re-running it reuses the folder,
//! another workflow or a foreign non-empty folder is refused.

use std::path::Path;

use tg_app::output::claim_out_dir;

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
