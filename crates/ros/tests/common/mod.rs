//! What the bag tests share: the driver's JointState topic and a bag writer set up as rosbag2
//! sets up its files.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use tg_ros::msg::SCHEMA_JOINT_STATE;

/// The joint-state topic of the Kinova driver.
pub const TOPIC: &str = "/m1n6s200_driver/out/joint_state";

/// A bag at `path` (`ros2` profile, the mcap crate's default zstd chunks) and the id of its
/// CDR JointState channel on [`TOPIC`], the first schema and channel of the file.
pub fn bag_writer(path: &Path) -> (mcap::Writer<BufWriter<File>>, u16) {
    let file = File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(BufWriter::new(file))
        .unwrap();
    let js = w.add_schema(SCHEMA_JOINT_STATE, "ros2msg", b"").unwrap();
    let ch = w.add_channel(js, TOPIC, "cdr", &BTreeMap::new()).unwrap();
    (w, ch)
}
