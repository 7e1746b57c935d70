//! The two keys of a rosbag2 `metadata.yaml` this reader needs: `storage_identifier` and
//! `relative_file_paths` (the split files, in the order rosbag2 wrote them), under
//! `rosbag2_bagfile_information`.
//!
//! The workspace has no YAML crate (and `serde_yaml` is no longer kept), so this is a small
//! parser of the block style rosbag2 writes (yaml-cpp's emitter), bounded in what it keeps:
//! the file size is checked before it is read ([`MAX_METADATA_BYTES`]), at most
//! [`MAX_SPLIT_FILES`] names of at most [`MAX_PATH_BYTES`] bytes each are kept, and the text is
//! walked once, line by line. It reads the top-level mapping's children by their indentation,
//! so a topic or type name that happens to read `relative_file_paths:` deeper down is never
//! taken for the key; block sequences (`- a`) and flow sequences (`[a, b]`, `[]`) of plain,
//! single- or double-quoted scalars are read, anything else under the key is an error naming
//! the line.
//!
//! ```
//! let m = tg_ros::metadata::parse(
//!     "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
//!      relative_file_paths:\n    - run_0.mcap\n    - \"run_1.mcap\"\n",
//! )
//! .unwrap();
//! assert_eq!(m.storage_identifier.as_deref(), Some("mcap"));
//! assert_eq!(m.relative_file_paths, ["run_0.mcap", "run_1.mcap"]);
//! ```

/// Largest `metadata.yaml` read, bytes: rosbag2 writes a few hundred bytes per topic and per
/// split file, so 16 MiB holds tens of thousands of both.
pub const MAX_METADATA_BYTES: u64 = 16 << 20;
/// Most split files a bag may list (a week of one-minute splits is about 10 000).
pub const MAX_SPLIT_FILES: usize = 100_000;
/// Longest listed file name, bytes (Linux's `PATH_MAX`).
pub const MAX_PATH_BYTES: usize = 4096;

/// The top-level key of a rosbag2 `metadata.yaml`.
const ROOT: &str = "rosbag2_bagfile_information";

/// What [`parse`] takes from a `metadata.yaml`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Rosbag2Metadata {
    /// `storage_identifier` (`mcap`, `sqlite3`), if present.
    pub storage_identifier: Option<String>,
    /// `relative_file_paths`, in order: the split files relative to the bag directory.
    pub relative_file_paths: Vec<String>,
}

/// Parses the keys of [`Rosbag2Metadata`] from the text of a `metadata.yaml`.
///
/// # Errors
/// A message naming the line at fault: no `rosbag2_bagfile_information` mapping, no
/// `relative_file_paths` key under it, a value under the key that is not a sequence of
/// scalars, more than [`MAX_SPLIT_FILES`] names or a name longer than [`MAX_PATH_BYTES`].
pub fn parse(text: &str) -> Result<Rosbag2Metadata, String> {
    let lines: Vec<(usize, usize, &str)> = text
        .lines()
        .enumerate()
        .filter_map(|(i, raw)| {
            let content = strip_comment(raw);
            let trimmed = content.trim_start_matches(' ');
            (!trimmed.trim().is_empty() && !raw.trim_start().starts_with("---"))
                .then(|| (i + 1, content.len() - trimmed.len(), trimmed.trim_end()))
        })
        .collect();
    let root = lines
        .iter()
        .position(|&(_, indent, l)| indent == 0 && key_of(l) == Some(ROOT))
        .ok_or_else(|| format!("it has no top-level `{ROOT}:` mapping"))?;
    let Some(&(_, child, _)) = lines.get(root + 1).filter(|&&(_, i, _)| i > 0) else {
        return Err(format!("its `{ROOT}:` mapping is empty"));
    };
    let mut out = Rosbag2Metadata::default();
    let mut found = false;
    let mut k = root + 1;
    while k < lines.len() && lines[k].1 >= child {
        let (line_no, indent, line) = lines[k];
        k += 1;
        if indent != child {
            continue; // deeper: the value of another key
        }
        match key_of(line) {
            Some("storage_identifier") => {
                out.storage_identifier = Some(unquote(value_of(line), line_no)?);
            }
            Some("relative_file_paths") => {
                found = true;
                let inline = value_of(line);
                if !inline.is_empty() {
                    out.relative_file_paths = flow_sequence(inline, line_no)?;
                    continue;
                }
                // Block items: `- name`, at the key's indentation or deeper, all at one.
                let item_indent = lines.get(k).map(|l| l.1).filter(|&i| i >= child);
                while let Some(&(line_no, indent, line)) = lines.get(k) {
                    if Some(indent) != item_indent || !is_item(line) {
                        if indent > child && item_indent.is_some_and(|i| indent > i) {
                            return Err(format!(
                                "line {line_no}: relative_file_paths holds something other \
                                 than file names"
                            ));
                        }
                        break;
                    }
                    push(
                        &mut out.relative_file_paths,
                        unquote(line[1..].trim(), line_no)?,
                        line_no,
                    )?;
                    k += 1;
                }
            }
            _ => {}
        }
    }
    if !found {
        return Err(format!("its `{ROOT}:` has no `relative_file_paths:` key"));
    }
    Ok(out)
}

fn is_item(line: &str) -> bool {
    line == "-" || line.starts_with("- ")
}

/// `key` of a `key:` or `key: value` line (plain keys only, as rosbag2 writes them).
fn key_of(line: &str) -> Option<&str> {
    let (key, rest) = line.split_once(':')?;
    (rest.is_empty() || rest.starts_with(' ')).then_some(key.trim())
}

/// The text after `key:`, trimmed.
fn value_of(line: &str) -> &str {
    line.split_once(':').map_or("", |(_, v)| v.trim())
}

/// The line without a trailing `# comment` (a `#` at the start or after a space, outside
/// quotes).
fn strip_comment(line: &str) -> &str {
    let (mut single, mut double, mut prev) = (false, false, ' ');
    for (i, c) in line.char_indices() {
        match c {
            '\'' if !double => single = !single,
            '"' if !single => double = !double,
            '#' if !single && !double && (prev == ' ' || prev == '\t') => return &line[..i],
            _ => {}
        }
        prev = c;
    }
    line
}

fn push(v: &mut Vec<String>, name: String, line_no: usize) -> Result<(), String> {
    if name.is_empty() {
        return Err(format!(
            "line {line_no}: an empty entry in relative_file_paths"
        ));
    }
    if v.len() >= MAX_SPLIT_FILES {
        return Err(format!(
            "line {line_no}: relative_file_paths lists more than {MAX_SPLIT_FILES} files"
        ));
    }
    if name.len() > MAX_PATH_BYTES {
        return Err(format!(
            "line {line_no}: a listed file name has {} bytes, over the limit of {MAX_PATH_BYTES}",
            name.len()
        ));
    }
    v.push(name);
    Ok(())
}

/// `[a, "b", 'c']` or `[]`.
fn flow_sequence(value: &str, line_no: usize) -> Result<Vec<String>, String> {
    let inner = value
        .strip_prefix('[')
        .and_then(|v| v.strip_suffix(']'))
        .ok_or_else(|| {
            format!("line {line_no}: relative_file_paths is `{value}`, not a list of file names")
        })?;
    let (mut pieces, mut start, mut single, mut double) = (Vec::new(), 0, false, false);
    for (i, c) in inner.char_indices() {
        match c {
            '\'' if !double => single = !single,
            '"' if !single => double = !double,
            ',' if !single && !double => {
                pieces.push(inner[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    pieces.push(inner[start..].trim());
    if pieces.last().is_some_and(|p| p.is_empty()) {
        pieces.pop(); // `[]`, or a trailing comma
    }
    let mut out = Vec::new();
    for item in pieces {
        if item.is_empty() {
            return Err(format!(
                "line {line_no}: an empty entry in relative_file_paths"
            ));
        }
        push(&mut out, unquote(item, line_no)?, line_no)?;
    }
    Ok(out)
}

/// A plain, `'single'` or `"double"` quoted scalar.
fn unquote(s: &str, line_no: usize) -> Result<String, String> {
    let bad = || format!("line {line_no}: `{s}` is not a plain or quoted name");
    if let Some(inner) = s.strip_prefix('"') {
        let inner = inner.strip_suffix('"').ok_or_else(bad)?;
        let mut out = String::with_capacity(inner.len());
        let mut chars = inner.chars();
        while let Some(c) = chars.next() {
            if c == '\\' {
                match chars.next().ok_or_else(bad)? {
                    '\\' => out.push('\\'),
                    '"' => out.push('"'),
                    '/' => out.push('/'),
                    't' => out.push('\t'),
                    ' ' => out.push(' '),
                    _ => return Err(bad()),
                }
            } else if c == '"' {
                return Err(bad());
            } else {
                out.push(c);
            }
        }
        Ok(out)
    } else if let Some(inner) = s.strip_prefix('\'') {
        let inner = inner.strip_suffix('\'').ok_or_else(bad)?;
        if inner.replace("''", "").contains('\'') {
            return Err(bad());
        }
        Ok(inner.replace("''", "'"))
    } else if s.starts_with(['[', '{', '&', '*', '!', '|', '>']) {
        Err(bad())
    } else {
        Ok(s.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The metadata.yaml of a real rosbag2 (Humble, MCAP storage, two splits), abridged.
    const HUMBLE: &str = "rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 12000000
  starting_time:
    nanoseconds_since_epoch: 1765324800000000000
  message_count: 12
  topics_with_message_count:
    - topic_metadata:
        name: /relative_file_paths
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles: \"- history: 3\\n  depth: 0\\n\"
      message_count: 12
  compression_format: \"\"
  compression_mode: \"\"
  relative_file_paths:
  - bag_1.mcap   # written second
  - 'bag_0.mcap'
  files:
  - path: bag_1.mcap
    message_count: 6
";

    #[test]
    fn a_real_metadata_gives_its_files_in_its_order() {
        let m = parse(HUMBLE).unwrap();
        assert_eq!(m.storage_identifier.as_deref(), Some("mcap"));
        assert_eq!(m.relative_file_paths, ["bag_1.mcap", "bag_0.mcap"]);
        let flow =
            parse("rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap, \"b, c.mcap\"]\n")
                .unwrap();
        assert_eq!(flow.relative_file_paths, ["a.mcap", "b, c.mcap"]);
        let empty = parse("rosbag2_bagfile_information:\n  relative_file_paths: []\n").unwrap();
        assert!(empty.relative_file_paths.is_empty());
    }

    #[test]
    fn what_is_not_a_list_of_names_is_an_error_naming_the_line() {
        for (text, says) in [
            ("storage_identifier: mcap\n", "no top-level"),
            ("rosbag2_bagfile_information:\n", "is empty"),
            (
                "rosbag2_bagfile_information:\n  version: 5\n",
                "no `relative_file_paths:`",
            ),
            (
                "rosbag2_bagfile_information:\n  relative_file_paths: bag_0.mcap\n",
                "line 2",
            ),
            (
                "rosbag2_bagfile_information:\n  relative_file_paths:\n    - a\n      - b\n",
                "line 4",
            ),
            (
                "rosbag2_bagfile_information:\n  relative_file_paths:\n    - \"a\n",
                "line 3",
            ),
            (
                "rosbag2_bagfile_information:\n  relative_file_paths:\n    - {path: a}\n",
                "line 3",
            ),
        ] {
            let e = parse(text).unwrap_err();
            assert!(e.contains(says), "{text:?}: {e}");
        }
        let long = format!(
            "rosbag2_bagfile_information:\n  relative_file_paths:\n    - {}\n",
            "x".repeat(MAX_PATH_BYTES + 1)
        );
        assert!(parse(&long).unwrap_err().contains("over the limit"));
    }
}
