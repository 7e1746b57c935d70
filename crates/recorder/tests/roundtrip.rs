//! Write a short run with every topic, read it back, and compare every value with the fixture.

mod common;

use std::collections::BTreeMap;

use common::*;
use serde_json::Value;
use tg_recorder::*;

const TICKS: u64 = 2500;

fn write_run(name: &str, threaded: bool) -> (std::path::PathBuf, RecordingStats) {
    let path = temp_path(name);
    let mut rec = builder()
        .options(RecorderOptions {
            threaded,
            ..Default::default()
        })
        .create(&path)
        .unwrap();
    for k in 0..TICKS {
        record(&mut rec, k).unwrap();
    }
    let mut extra = BTreeMap::new();
    extra.insert("grasp.success".to_string(), "true".to_string());
    rec.add_metadata("run_result", extra).unwrap();
    let stats = rec.finish().unwrap();
    (path, stats)
}

fn assert_close(a: f64, b: f64, what: &str) {
    // JSON keeps f64 exactly (shortest round-trip representation).
    assert!(a == b || (a.is_nan() && b.is_nan()), "{what}: {a} != {b}");
}

#[test]
fn every_topic_reads_back_exactly() {
    let (path, stats) = write_run("roundtrip", true);
    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.topic_counts["/joint_states"], TICKS);
    assert_eq!(
        stats.topic_counts["/tf"],
        TICKS / 10,
        "tf is decimated to 100 Hz"
    );
    assert_eq!(
        stats.topic_counts["/scene"], 2,
        "scene at t = 0 and t = 2 s"
    );
    assert_eq!(stats.topic_counts["/events"], 2);
    assert!(
        stats.chunks >= 3,
        "flushed at every simulated second: {} chunks",
        stats.chunks
    );
    assert_eq!(stats.time_range_ns, Some((0, (TICKS - 1) * DT_NS)));

    let run = read_recording(&path).unwrap();
    assert!(run.truncated.is_none(), "{:?}", run.truncated);
    assert!(run.library.starts_with("tg-recorder/"));
    let expected_schemas: BTreeMap<&str, &str> = topics::TOPICS.into_iter().collect();
    assert_eq!(run.schema_names(), expected_schemas);
    for (topic, d) in &run.topics {
        assert_eq!(d.info.schema_encoding, "jsonschema", "{topic}");
        assert_eq!(d.info.message_encoding, "json", "{topic}");
        assert_eq!(d.info.count, stats.topic_counts[topic], "{topic}");
    }
    assert!((run.topic("/joint_states").unwrap().info.rate_hz().unwrap() - 1000.0).abs() < 1e-6);

    let info = &run.metadata["run_info"];
    assert_eq!(info["seed"], "42");
    assert_eq!(info["program_version"], "test");
    assert_eq!(info["calibration_model"], "none");
    assert_eq!(info["param.v_dz"], "0.0055");
    assert_eq!(info["joint_names"], JOINTS.join(","));
    assert_eq!(run.metadata["run_result"]["grasp.success"], "true");

    let js = &run.require("/joint_states").unwrap().columns;
    let jt = &run.require("/joint_torques").unwrap().columns;
    let we = &run.require("/wrench/estimated").unwrap().columns;
    let wt = &run.require("/wrench/true").unwrap().columns;
    let ctl = &run.require("/controller").unwrap().columns;
    for k in 0..TICKS {
        let r = k as usize;
        assert_eq!(js.t_ns()[r], k * DT_NS);
        let d = tick(k);
        for j in 0..6 {
            assert_eq!(js.text(&format!("joints[{j}].name")).unwrap()[r], JOINTS[j]);
            for (field, c) in [("position", 0), ("velocity", 1), ("effort", 2)] {
                let v = js.get(&format!("joints[{j}].{field}")).unwrap()[r];
                assert_close(v, value(k, j, c), field);
            }
            for (field, c) in [
                ("measured", 2),
                ("bias", 3),
                ("interaction", 4),
                ("true_transmitted", 5),
            ] {
                assert_close(
                    jt.get(&format!("{field}[{j}]")).unwrap()[r],
                    value(k, j, c),
                    field,
                );
            }
            assert!(jt.get(&format!("true_external[{j}]")).unwrap()[r].is_nan());
            assert_close(
                ctl.get(&format!("joint_velocity_command[{j}]")).unwrap()[r],
                value(k, j, 13),
                "qd command",
            );
        }
        for (i, axis) in [
            "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
        ]
        .iter()
        .enumerate()
        {
            assert_close(we.get(axis).unwrap()[r], d.west.wrench_hand[i], axis);
            assert_close(wt.get(axis).unwrap()[r], d.wtrue.wrench_hand[i], axis);
            let sigma = format!(
                "{}_sigma.{}",
                &axis[..axis.len() - 2],
                &axis[axis.len() - 1..]
            );
            assert_close(
                we.get(&sigma).unwrap()[r],
                d.west.sigma_hand.unwrap()[i],
                &sigma,
            );
            let twist = [
                "linear.x",
                "linear.y",
                "linear.z",
                "angular.x",
                "angular.y",
                "angular.z",
            ][i];
            assert_close(
                ctl.get(&format!("velocity_state.{twist}")).unwrap()[r],
                d.ctl.velocity_state_hand[i],
                twist,
            );
            assert_close(
                ctl.get(&format!("twist_command.{twist}")).unwrap()[r],
                d.ctl.twist_command_hand[i],
                twist,
            );
        }
        assert_eq!(we.text("frame_id").unwrap()[r], "m1n6s200_end_effector");
        assert_eq!(ctl.text("status").unwrap()[r], d.ctl.status.as_str());
        assert_eq!(ctl.text("fault").unwrap()[r], "");
        assert_close(
            ctl.get("finger_command").unwrap()[r],
            d.ctl.finger_command,
            "finger",
        );
        assert_close(
            ctl.get("manipulability").unwrap()[r],
            d.ctl.manipulability,
            "manipulability",
        );
    }
    assert!(
        wt.get("force_sigma.x").is_none(),
        "the true wrench carries no sigma"
    );

    // The live topics: the driver's wrench in the base frame, the loop's timing with the
    // figures a tick lacks left out (read as NaN).
    let wd = &run.require(topics::WRENCH_DRIVER).unwrap().columns;
    let lt = &run.require(topics::LOOP_TIMING).unwrap().columns;
    let wf = &run.require(topics::WRENCH_FILTERED).unwrap().columns;
    assert_eq!(wf.t_ns(), wd.t_ns());
    assert_eq!(wd.len() as u64, TICKS / 10);
    assert_eq!(lt.len() as u64, TICKS / 10);
    for (r, &t) in wd.t_ns().iter().enumerate() {
        let (wrench, timing) = live(t / DT_NS);
        for (i, axis) in [
            "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
        ]
        .iter()
        .enumerate()
        {
            assert_close(wd.get(axis).unwrap()[r], wrench.wrench_base[i], axis);
            assert_close(wf.get(axis).unwrap()[r], 0.5 * wrench.wrench_base[i], axis);
        }
        assert_eq!(wd.text("frame_id").unwrap()[r], BASE);
        assert_eq!(wf.text("frame_id").unwrap()[r], "m1n6s200_end_effector");
        assert_eq!(lt.t_ns()[r], t);
        for (field, v) in [
            ("period", timing.period),
            ("jitter", timing.jitter),
            ("latency", timing.latency),
            ("sample_age", timing.sample_age),
        ] {
            let read = lt.get(field).unwrap()[r];
            match v {
                Some(v) => assert_close(read, v, field),
                None => assert!(read.is_nan(), "{field} at {t} ns: {read}"),
            }
        }
        assert_eq!(lt.text("action").unwrap()[r], timing.action.as_str());
        assert_eq!(lt.text("phase").unwrap()[r], "running");
    }

    let tf = &run.require("/tf").unwrap().columns;
    for (r, &t) in tf.t_ns().iter().enumerate() {
        let k = t / DT_NS;
        assert_eq!(k % 10, 0);
        let d = tick(k);
        for (i, p) in d.tf.as_slice().iter().enumerate() {
            let child = tf.text(&format!("transforms[{i}].child_frame_id")).unwrap()[r].clone();
            let expected_child = LINKS.get(i).copied().unwrap_or("object");
            assert_eq!(child, expected_child);
            assert_eq!(
                tf.text(&format!("transforms[{i}].parent_frame_id"))
                    .unwrap()[r],
                BASE
            );
            assert_close(
                tf.get(&format!("transforms[{i}].translation.x")).unwrap()[r],
                p.translation[0],
                "tx",
            );
            assert_close(
                tf.get(&format!("transforms[{i}].rotation.w")).unwrap()[r],
                p.rotation_xyzw[3],
                "qw",
            );
        }
    }

    let scene = &run.require("/scene").unwrap().columns;
    assert_eq!(scene.t_ns(), &[0, 2_000_000_000]);
    assert_eq!(scene.text("entities[0].id").unwrap()[0], "table");
    assert_eq!(scene.text("entities[1].frame_id").unwrap()[0], "object");
    assert_eq!(scene.get("entities[1].frame_locked").unwrap()[0], 1.0);
    assert_close(
        scene.get("entities[1].cylinders[0].size.z").unwrap()[0],
        0.123,
        "can height",
    );
    assert_close(
        scene.get("entities[0].cubes[0].size.x").unwrap()[0],
        0.8,
        "table",
    );

    let ev = &run.require("/events").unwrap().columns;
    assert_eq!(ev.t_ns(), &[500 * DT_NS, 900 * DT_NS]);
    assert_eq!(ev.text("kind").unwrap(), &["contact", "closing"]);
    assert_eq!(ev.text("detail").unwrap()[1], "from the test fixture");

    let text = run.describe();
    assert!(
        text.contains("foxglove.JointStates") && text.contains("complete"),
        "{text}"
    );
    std::fs::remove_file(&path).ok();
}

#[test]
fn inline_and_threaded_recordings_hold_the_same_data() {
    let (a, _) = write_run("same_threaded", true);
    let (b, _) = write_run("same_inline", false);
    let (ra, rb) = (read_recording(&a).unwrap(), read_recording(&b).unwrap());
    assert_eq!(
        ra.topics.keys().collect::<Vec<_>>(),
        rb.topics.keys().collect::<Vec<_>>()
    );
    for (topic, da) in &ra.topics {
        let db = &rb.topics[topic];
        assert_eq!(da.info, db.info, "{topic}");
        assert_eq!(da.columns.t_ns(), db.columns.t_ns(), "{topic}");
        assert_eq!(
            da.columns.numeric_names(),
            db.columns.numeric_names(),
            "{topic}"
        );
        for name in da.columns.numeric_names() {
            let (x, y) = (da.columns.get(name).unwrap(), db.columns.get(name).unwrap());
            assert!(
                x.iter()
                    .zip(y)
                    .all(|(p, q)| p == q || (p.is_nan() && q.is_nan())),
                "{topic} {name}"
            );
        }
        for name in da.columns.text_names() {
            assert_eq!(
                da.columns.text(name),
                db.columns.text(name),
                "{topic} {name}"
            );
        }
    }
    std::fs::remove_file(&a).ok();
    std::fs::remove_file(&b).ok();
}

#[test]
fn free_motion_columns_come_from_joint_states() {
    let (path, _) = write_run("free_motion", true);
    let run = read_recording(&path).unwrap();
    let fm = FreeMotionColumns::from_recording(&run).unwrap();
    assert_eq!(
        FreeMotionColumns::read(&path).unwrap(),
        fm,
        "decoding only the joint topics gives the same samples"
    );
    assert_eq!(fm.joint_names, JOINTS);
    assert_eq!((fm.dof(), fm.len(), fm.skipped), (6, TICKS as usize, 0));
    for k in [0u64, 1, 1234, TICKS - 1] {
        let r = k as usize;
        assert_eq!(fm.t[r], k as f64 * 1e-3);
        for j in 0..6 {
            assert_eq!(fm.q[r * 6 + j], value(k, j, 0));
            assert_eq!(fm.qd[r * 6 + j], value(k, j, 1));
            assert_eq!(fm.tau[r * 6 + j], value(k, j, 2));
        }
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn every_message_validates_against_the_schema_in_the_file() {
    let (path, _) = write_run("validate", true);
    let bytes = std::fs::read(&path).unwrap();
    let mut checked = BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let schema: Value = serde_json::from_slice(&schema.data).unwrap();
        let msg: Value = serde_json::from_slice(&m.data).unwrap();
        if let Err(e) = validate(&schema, &msg, "$") {
            panic!(
                "{} message at {} ns does not validate: {e}\n{msg}",
                m.channel.topic, m.log_time
            );
        }
        *checked.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(checked.len(), topics::TOPICS.len());
    // The validator itself must reject what the schemas forbid.
    let wrench: Value =
        serde_json::from_str(topics::schema("tactile_grasp.Wrench").unwrap().json).unwrap();
    let bad = serde_json::json!({"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "hand", "force": {"x": 1.0, "y": 2.0}, "torque": {"x": 0, "y": 0, "z": 0}});
    assert!(validate(&wrench, &bad, "$").is_err());
    let bad = serde_json::json!({"timestamp": {"sec": 0, "nsec": 2_000_000_000u64}, "frame_id": "hand", "force": {"x": 1.0, "y": 2.0, "z": 0}, "torque": {"x": 0, "y": 0, "z": 0}});
    assert!(validate(&wrench, &bad, "$").is_err());
    std::fs::remove_file(&path).ok();
}

/// The subset of JSON Schema the shipped schemas use: type, properties, required, items,
/// minimum, maximum, maxItems, enum, oneOf of consts.
fn validate(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => return Err(format!("{at}: bad type keyword")),
        };
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        });
        if !ok {
            return Err(format!("{at}: {v} is not of type {types:?}"));
        }
    }
    if let (Some(min), Some(x)) = (schema.get("minimum").and_then(Value::as_f64), v.as_f64()) {
        if x < min {
            return Err(format!("{at}: {x} < minimum {min}"));
        }
    }
    if let (Some(max), Some(x)) = (schema.get("maximum").and_then(Value::as_f64), v.as_f64()) {
        if x > max {
            return Err(format!("{at}: {x} > maximum {max}"));
        }
    }
    if let Some(values) = schema.get("enum").and_then(Value::as_array) {
        if !values.contains(v) {
            return Err(format!("{at}: {v} not in enum"));
        }
    }
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        if options.iter().filter(|o| o.get("const") == Some(v)).count() != 1 {
            return Err(format!("{at}: {v} matches no oneOf const"));
        }
    }
    if let Some(obj) = v.as_object() {
        for r in schema
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let key = r.as_str().unwrap();
            if !obj.contains_key(key) {
                return Err(format!("{at}: missing required {key}"));
            }
        }
        if let Some(props) = schema.get("properties").and_then(Value::as_object) {
            for (k, val) in obj {
                match props.get(k) {
                    Some(p) => validate(p, val, &format!("{at}.{k}"))?,
                    None => return Err(format!("{at}: field {k} is not in the schema")),
                }
            }
        }
    }
    if let Some(items) = v.as_array() {
        if let Some(max) = schema.get("maxItems").and_then(Value::as_u64) {
            if items.len() as u64 > max {
                return Err(format!("{at}: {} items > maxItems {max}", items.len()));
            }
        }
        if let Some(item_schema) = schema.get("items") {
            for (i, item) in items.iter().enumerate() {
                validate(item_schema, item, &format!("{at}[{i}]"))?;
            }
        }
    }
    Ok(())
}

#[test]
fn a_file_cut_anywhere_reads_as_a_prefix() {
    let (path, _) = write_run("cut", true);
    let bytes = std::fs::read(&path).unwrap();
    let full = read_recording(&path).unwrap();
    let cut_path = temp_path("cut_copy");
    let mut last_count = 0;
    // Cut inside the header, the first chunk, later chunks, the summary and the footer.
    let cuts = [
        20usize,
        300,
        bytes.len() / 7,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() - 200,
        bytes.len() - 5,
    ];
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let run = match read_recording(&cut_path) {
            Ok(r) => r,
            Err(RecorderError::NotMcap { .. }) if cut < 100 => continue,
            Err(e) => panic!("cut at {cut}: {e}"),
        };
        let t = run
            .truncated
            .as_ref()
            .unwrap_or_else(|| panic!("cut at {cut} not reported"));
        assert!(t.bytes_read <= cut as u64);
        assert!(run.message_count() >= last_count, "later cuts keep more");
        last_count = run.message_count();
        for (topic, d) in &run.topics {
            let f = &full.topics[topic].columns;
            let n = d.columns.len();
            assert_eq!(d.columns.t_ns(), &f.t_ns()[..n], "{topic} at cut {cut}");
            for name in d.columns.numeric_names() {
                let (a, b) = (d.columns.get(name).unwrap(), &f.get(name).unwrap()[..n]);
                assert!(
                    a.iter()
                        .zip(b)
                        .all(|(x, y)| x == y || (x.is_nan() && y.is_nan())),
                    "{topic} {name}"
                );
            }
        }
        assert!(run.describe().contains("TRUNCATED"));
    }
    assert_eq!(
        last_count,
        full.message_count(),
        "a cut in the footer loses no message"
    );
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&cut_path).ok();
}

#[test]
fn drop_and_panic_still_finish_the_file() {
    let path = temp_path("dropped");
    {
        let mut rec = builder().create(&path).unwrap();
        for k in 0..300 {
            record(&mut rec, k).unwrap();
        }
    }
    let run = read_recording(&path).unwrap();
    assert!(run.truncated.is_none());
    assert_eq!(run.topic("/joint_states").unwrap().info.count, 300);

    let p2 = path.clone();
    let result = std::panic::catch_unwind(move || {
        let mut rec = builder().create(&p2).unwrap();
        for k in 0..400 {
            record(&mut rec, k).unwrap();
        }
        panic!("controller bug");
    });
    assert!(result.is_err());
    let run = read_recording(&path).unwrap();
    assert!(run.truncated.is_none());
    assert_eq!(run.topic("/controller").unwrap().info.count, 400);
    std::fs::remove_file(&path).ok();
}

#[test]
fn bad_input_gives_typed_errors() {
    let path = temp_path("errors");
    let mut rec = builder().create(&path).unwrap();
    let m = JointStatesSample::new(0, &[0.0; 5], &[0.0; 5], &[0.0; 5]).unwrap();
    let e = rec.record_joint_states(&m).unwrap_err();
    assert!(
        matches!(
            e,
            RecorderError::WrongLength {
                topic: "/joint_states",
                field: "position",
                expected: 6,
                actual: 5
            }
        ),
        "{e}"
    );
    let e = rec.record_frames(&FramePoses::new(0)).unwrap_err();
    assert!(
        matches!(
            e,
            RecorderError::WrongLength {
                topic: "/tf",
                expected: 8,
                actual: 0,
                ..
            }
        ),
        "{e}"
    );
    let mut ctl = tick(0).ctl;
    ctl.joint_velocity_command = JointVector::EMPTY;
    assert!(rec.record_controller(&ctl).is_err());
    rec.finish().unwrap();

    let e = Recorder::builder(Vec::<String>::new())
        .create(&path)
        .unwrap_err();
    assert!(matches!(e, RecorderError::Config { .. }), "{e}");
    let e = Recorder::builder(["a", "a"]).create(&path).unwrap_err();
    assert!(e.to_string().contains("'a' given twice"), "{e}");
    // A full disk: the header cannot be written, and the error names the file.
    let e = Recorder::builder(["a"]).create("/dev/full").unwrap_err();
    assert!(
        matches!(e, RecorderError::Write { .. }) && e.to_string().contains("/dev/full"),
        "{e}"
    );
    let e = Recorder::builder(["a"])
        .create("/nonexistent-dir/x.mcap")
        .unwrap_err();
    assert!(e.to_string().contains("/nonexistent-dir/x.mcap"), "{e}");

    let run = read_recording(&path).unwrap();
    let e = run.require("/camera").unwrap_err();
    assert!(e.to_string().contains("has no topic /camera"), "{e}");
    let e = FreeMotionColumns::from_recording(
        &read_recording_with(
            &path,
            &ReadOptions {
                decode: false,
                topics: None,
            },
        )
        .unwrap(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("/joint_states") && e.to_string().contains("not decoded"),
        "{e}"
    );

    let not_mcap = temp_path("not_mcap");
    std::fs::write(&not_mcap, b"t,q1\n0,0\n").unwrap();
    let e = read_recording(&not_mcap).unwrap_err();
    assert!(
        matches!(e, RecorderError::NotMcap { .. }) && e.to_string().contains("not_mcap"),
        "{e}"
    );
    let e = read_recording("/nonexistent.mcap").unwrap_err();
    assert!(matches!(e, RecorderError::Io { action: "open", .. }), "{e}");
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&not_mcap).ok();
}

#[test]
fn read_options_skip_decoding_but_keep_counts() {
    let (path, stats) = write_run("options", true);
    let run = read_recording_with(
        &path,
        &ReadOptions {
            decode: true,
            topics: Some(vec!["/events".into()]),
        },
    )
    .unwrap();
    for (topic, d) in &run.topics {
        assert_eq!(d.info.count, stats.topic_counts[topic]);
        assert_eq!(d.info.decoded, topic == "/events", "{topic}");
        assert_eq!(d.columns.is_empty(), topic != "/events", "{topic}");
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn foreign_channels_are_counted_and_bad_json_is_named() {
    use std::collections::BTreeMap;
    let path = temp_path("foreign");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new().create(file).unwrap();
        let proto = w.add_schema("pkg.Thing", "protobuf", b"\x00").unwrap();
        let json = w.add_schema("pkg.Json", "jsonschema", b"{}").unwrap();
        let a = w
            .add_channel(proto, "/proto", "protobuf", &BTreeMap::new())
            .unwrap();
        let b = w
            .add_channel(json, "/broken", "json", &BTreeMap::new())
            .unwrap();
        for (i, (ch, data)) in [(a, &b"\x08\x01"[..]), (b, &b"{\"x\": 1"[..])]
            .into_iter()
            .enumerate()
        {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 1,
                log_time: 5 + i as u64,
                publish_time: 5,
            };
            w.write_to_known_channel(&h, data).unwrap();
        }
        w.finish().unwrap();
    }
    let e = read_recording(&path).unwrap_err();
    assert!(
        matches!(&e, RecorderError::Decode { topic, log_time_ns: 6, .. } if topic == "/broken"),
        "{e}"
    );
    assert!(
        e.to_string().contains("foreign") && e.to_string().contains("/broken"),
        "{e}"
    );
    let run = read_recording_with(
        &path,
        &ReadOptions {
            decode: true,
            topics: Some(vec!["/proto".into()]),
        },
    )
    .unwrap();
    let p = &run.topics["/proto"];
    assert_eq!(
        (p.info.count, p.info.decoded, p.info.schema_name.as_str()),
        (1, false, "pkg.Thing")
    );
    assert_eq!(run.topics["/broken"].info.count, 1);
    std::fs::remove_file(&path).ok();
}

/// Keeps every core busy until dropped (or for at most `max`, so a hung test cannot leave the
/// machine loaded): the logger thread then gets only a share of a core.
struct Load {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    fn start(max: std::time::Duration) -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let threads = (0..cores)
            .map(|i| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let start = std::time::Instant::now();
                    let mut x = i as u64 | 1;
                    while !stop.load(Ordering::Relaxed) && start.elapsed() < max {
                        for _ in 0..10_000 {
                            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                        }
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            t.join().ok();
        }
    }
}

#[test]
fn a_loaded_machine_loses_no_message() {
    let _load = Load::start(std::time::Duration::from_secs(60));
    let path = temp_path("loaded");
    // A small queue makes the logger fall behind for sure, so the wait path is exercised.
    let mut rec = builder()
        .options(RecorderOptions {
            channel_capacity: 32,
            ..Default::default()
        })
        .create(&path)
        .unwrap();
    for k in 0..TICKS {
        record(&mut rec, k).unwrap();
    }
    let stats = rec.finish().unwrap();
    assert!(
        stats.blocked > 0,
        "the queue never filled: the test proves nothing"
    );
    assert_eq!((stats.dropped, stats.dropped_by_topic.len()), (0, 0));
    let run = read_recording(&path).unwrap();
    assert!(run.truncated.is_none(), "{:?}", run.truncated);
    for topic in [
        "/joint_states",
        "/joint_torques",
        "/wrench/estimated",
        "/wrench/true",
        "/controller",
    ] {
        let c = &run.require(topic).unwrap().columns;
        assert!(
            c.t_ns()
                .iter()
                .enumerate()
                .all(|(k, &t)| t == k as u64 * DT_NS)
                && c.len() as u64 == TICKS,
            "{topic}: {} of {TICKS} messages, or a gap",
            c.len()
        );
    }
    assert_eq!(run.require("/tf").unwrap().info.count, TICKS / 10);
    assert_eq!(run.require("/events").unwrap().info.count, 2);
    let js = &run.require("/joint_states").unwrap().columns;
    let q = js.get("joints[4].velocity").unwrap();
    assert!((0..TICKS).all(|k| q[k as usize] == value(k, 4, 1)));
    let md = &run.metadata[topics::RECORDER_STATS];
    assert_eq!(md["on_full"], "wait");
    assert_eq!(md["dropped"], "0");
    assert_eq!(md["blocked"], stats.blocked.to_string());
    assert_eq!(md["channel_capacity"], "32");
    std::fs::remove_file(&path).ok();
}

#[test]
fn the_opt_in_real_time_mode_counts_its_drops_in_the_file() {
    let path = temp_path("lossy");
    let mut rec = builder()
        .options(RecorderOptions {
            channel_capacity: 1,
            on_full: OnFull::Drop,
            max_block: std::time::Duration::ZERO,
            ..Default::default()
        })
        .create(&path)
        .unwrap();
    for k in 0..TICKS {
        record(&mut rec, k).unwrap();
    }
    assert!(rec.dropped() > 0, "a one-slot queue with no wait must drop");
    // Metadata is not tick data: it waits for room even in the lossy mode.
    for i in 0..50 {
        let mut m = BTreeMap::new();
        m.insert("i".to_string(), i.to_string());
        rec.add_metadata(format!("result_{i}"), m).unwrap();
    }
    let stats = rec.finish().unwrap();
    assert_eq!(stats.dropped, rec_dropped_sum(&stats));
    let run = read_recording(&path).unwrap();
    let md = &run.metadata[topics::RECORDER_STATS];
    assert_eq!(md["dropped"], stats.dropped.to_string());
    assert!(md["on_full"].starts_with("drop"), "{}", md["on_full"]);
    assert!((0..50).all(|i| run.metadata[&format!("result_{i}")]["i"] == i.to_string()));
    // What the file holds plus what was dropped is what was handed over, per topic.
    for (topic, handed) in [
        ("/joint_states", TICKS),
        ("/controller", TICKS),
        ("/tf", TICKS / 10),
    ] {
        let in_file = run.require(topic).unwrap().info.count;
        let dropped = stats.dropped_by_topic.get(topic).copied().unwrap_or(0);
        assert_eq!(in_file + dropped, handed, "{topic}");
        let key = format!("dropped.{topic}");
        assert_eq!(
            md.get(&key).map(String::as_str).unwrap_or("0"),
            dropped.to_string(),
            "{key}"
        );
    }
    std::fs::remove_file(&path).ok();
}

fn rec_dropped_sum(stats: &RecordingStats) -> u64 {
    stats.dropped_by_topic.values().sum()
}
