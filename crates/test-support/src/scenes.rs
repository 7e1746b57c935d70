//! Object-set files written for a test: scenes the bundled set does not have.

use std::path::{Path, PathBuf};

/// The bundled soda can, as its file.
const SODA_CAN: &str = include_str!("../../sim/data/objects/soda_can.toml");

/// The soda can 0.5 m straight in front of the base: the arm reaches the scene's own start,
/// and inverse kinematics does not converge 9 cm farther out (found by a search over
/// placements; the default one, 45 degrees to the right, reaches both).
const EDGE_PLACEMENT: &str = "\n[placement]\nx = 0.5\ny = 0.0\n";

/// Writes into `dir` (created if missing) a set of two scenes, one episode each: the plain can
/// and the can at the edge of reach, whose `far` start cannot be reached. Returns the set
/// file's path.
///
/// # Panics
/// If the folder or a file cannot be written (a test aid: the test fails).
pub fn edge_of_reach_set(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let edge =
        SODA_CAN.replace("name = \"soda_can\"", "name = \"can_at_the_edge\"") + EDGE_PLACEMENT;
    std::fs::write(dir.join("can.toml"), SODA_CAN).unwrap();
    std::fs::write(dir.join("edge.toml"), edge).unwrap();
    let set = dir.join("set.toml");
    std::fs::write(
        &set,
        "name = \"edge\"\n[[entry]]\nobject = \"can.toml\"\ncount = 1\nseed = 0\n\
         [[entry]]\nobject = \"edge.toml\"\ncount = 1\nseed = 0\n",
    )
    .unwrap();
    set
}
