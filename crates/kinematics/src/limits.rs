//! Bounded URDF input: size, nesting and element-count limits checked before the XML parser
//! runs, and the bounded file read.
//!
//! urdf-rs 0.10 parses with RustyXML into an element tree and then deserialises a re-printed
//! copy with serde-xml-rs (xml-rs). The tree is printed, converted, deserialised and dropped by
//! recursive functions, one stack frame chain per nesting level, so a document nested some
//! 30,000 levels deep overflows the stack (a SIGSEGV, not a panic). The scan below is a flat
//! loop over the bytes that counts depth and elements without recursing or allocating per
//! element, so hostile nesting is refused before any parser sees it.

use std::path::Path;

use crate::error::KinematicsError;

/// Limits on a URDF document, checked before it is parsed.
///
/// The defaults are far above any real robot (the largest URDF of `example-robot-data`, a
/// humanoid, is under 1 MiB, nests 6 levels and has a few thousand elements) and far below what
/// would exhaust memory or the stack.
///
/// ```
/// use tg_kinematics::{Description, KinematicsError, UrdfLimits};
/// let deep = format!("<robot name='r'>{}{}</robot>", "<a>".repeat(500), "</a>".repeat(500));
/// let err = Description::from_urdf_str(&deep).unwrap_err();
/// assert!(matches!(err, KinematicsError::UrdfLimitExceeded { limit: "max_depth", .. }));
/// let limits = UrdfLimits { max_depth: 1000, ..UrdfLimits::default() };
/// // Within the raised limit the document reaches the parser (and is a robot without links).
/// assert!(!matches!(
///     Description::from_urdf_str_with_limits(&deep, &limits),
///     Err(KinematicsError::UrdfLimitExceeded { .. })
/// ));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UrdfLimits {
    /// Largest document, bytes (default 64 MiB).
    pub max_bytes: usize,
    /// Deepest element nesting, the `<robot>` element being depth 1 (default 128). Raising it
    /// far above ~1,000 lets urdf-rs's recursive parser overflow the stack.
    pub max_depth: usize,
    /// Most elements in the document (default 1,000,000).
    pub max_elements: usize,
}

impl Default for UrdfLimits {
    fn default() -> Self {
        UrdfLimits {
            max_bytes: 64 << 20,
            max_depth: 128,
            max_elements: 1_000_000,
        }
    }
}

fn exceeded(limit: &'static str, value: usize, max: usize) -> KinematicsError {
    KinematicsError::UrdfLimitExceeded {
        file: None,
        limit,
        value,
        max,
    }
}

/// Reads a URDF file within `limits`: regular files only (not a directory, FIFO or device such
/// as `/dev/zero`), at most `max_bytes`, UTF-8.
///
/// # Errors
/// [`KinematicsError::Io`] when the file cannot be opened or read,
/// [`KinematicsError::NotARegularFile`], or [`KinematicsError::UrdfLimitExceeded`] (`max_bytes`),
/// each naming the file.
pub fn read_urdf_file(path: &Path, limits: &UrdfLimits) -> Result<String, KinematicsError> {
    use tg_input::InputFileError;
    tg_input::read_text(path, limits.max_bytes as u64, "URDF file").map_err(|e| match e {
        InputFileError::NotARegularFile { path, kind, .. } => {
            KinematicsError::NotARegularFile { path, kind }
        }
        InputFileError::TooLarge {
            path, size, max, ..
        } => KinematicsError::UrdfLimitExceeded {
            file: Some(path),
            limit: "max_bytes",
            value: usize::try_from(size).unwrap_or(usize::MAX),
            max: usize::try_from(max).unwrap_or(usize::MAX),
        },
        InputFileError::NotUtf8 { path, source, .. } => KinematicsError::Io {
            path,
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("not UTF-8 text: {source}"),
            ),
        },
        InputFileError::Io { path, source, .. } => KinematicsError::Io { path, source },
        // `InputFileError` is non-exhaustive; its message names the file.
        other => KinematicsError::Io {
            path: other.path().to_path_buf(),
            source: std::io::Error::other(other.to_string()),
        },
    })
}

/// What the scan learnt: the byte ranges of elements to drop before parsing, and why.
#[derive(Debug, Default)]
pub(crate) struct Scan {
    /// `<visual>` children of `<link>` and top-level `<material>` elements, and the second and
    /// later copies of a joint's single-valued child elements ([`SINGLE_JOINT_CHILDREN`]),
    /// sorted and disjoint.
    pub(crate) visual_spans: Vec<(usize, usize)>,
    /// One warning per dropped duplicate element.
    pub(crate) warnings: Vec<crate::UrdfWarning>,
}

/// The children a URDF `<joint>` has at most once. urdfdom reads each with
/// `FirstChildElement`, so a second copy is ignored there: the scan drops it as well (and says
/// so), rather than letting serde refuse the whole file with "duplicate field".
const SINGLE_JOINT_CHILDREN: [&[u8]; 9] = [
    b"origin",
    b"parent",
    b"child",
    b"axis",
    b"calibration",
    b"dynamics",
    b"limit",
    b"safety_controller",
    b"mimic",
];

/// Checks `text` against `limits` in one flat pass and finds the visual-only elements.
///
/// The scan is not a validating parser: it skips comments, CDATA, processing instructions and
/// declarations, honours quotes in tags, and counts every start tag. On anything malformed it
/// stops and leaves the verdict to the real parser; it never under-counts depth.
pub(crate) fn scan(text: &str, limits: &UrdfLimits) -> Result<Scan, KinematicsError> {
    if text.len() > limits.max_bytes {
        return Err(exceeded("max_bytes", text.len(), limits.max_bytes));
    }
    let b = text.as_bytes();
    let mut out = Scan::default();
    let mut depth = 0usize;
    let mut elements = 0usize;
    // Name of the open element at depth 1 (the robot's child), for the spans to strip.
    let mut top_child: &[u8] = b"";
    // Its start tag, and the single-valued joint children it has had so far.
    let mut top_tag: &[u8] = b"";
    let mut seen_children: Vec<&[u8]> = Vec::new();
    // Start offset and depth of the visual-only element being skipped.
    let mut stripping: Option<(usize, usize)> = None;
    let mut i = 0;
    while let Some(off) = memchr(b'<', &b[i..]) {
        let start = i + off;
        let rest = &b[start..];
        let skip_to = |end: &[u8]| find(&b[start..], end).map(|e| start + e + end.len());
        let next = if rest.starts_with(b"<!--") {
            skip_to(b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            skip_to(b"]]>")
        } else if rest.starts_with(b"<?") {
            skip_to(b"?>")
        } else if rest.starts_with(b"<!") {
            let end = skip_declaration(b, start);
            // A URDF has no DTD. Entity declarations are what "billion laughs" documents are
            // made of; RustyXML refuses an internal subset today, but that is its choice, not a
            // limit of ours, so they are refused here before any parser sees them.
            let decl = &b[start..end.unwrap_or(b.len())];
            if find(decl, b"<!ENTITY").is_some() || rest.starts_with(b"<!ENTITY") {
                return Err(KinematicsError::MalformedUrdf {
                    file: None,
                    message: format!(
                        "an XML entity declaration (<!ENTITY) at byte {start}: a URDF has no \
                         DTD, and entity expansion is not accepted"
                    ),
                });
            }
            end
        } else if rest.starts_with(b"</") {
            let end = tag_end(b, start);
            if let Some(end) = end {
                depth = depth.saturating_sub(1);
                if let Some((from, at)) = stripping {
                    if depth == at {
                        out.visual_spans.push((from, end));
                        stripping = None;
                    }
                }
            }
            end
        } else {
            let end = tag_end(b, start);
            if let Some(end) = end {
                elements += 1;
                if elements > limits.max_elements {
                    return Err(exceeded("max_elements", elements, limits.max_elements));
                }
                let name = tag_name(&b[start + 1..end]);
                let self_closing = b[end - 2] == b'/';
                let duplicate = stripping.is_none()
                    && depth == 2
                    && top_child == b"joint"
                    && SINGLE_JOINT_CHILDREN.contains(&name)
                    && {
                        let again = seen_children.contains(&name);
                        if !again {
                            seen_children.push(name);
                        }
                        again
                    };
                if duplicate {
                    out.warnings.push(crate::UrdfWarning::DuplicateElement {
                        joint: attribute(top_tag, b"name").unwrap_or_default(),
                        element: String::from_utf8_lossy(name).into_owned(),
                    });
                }
                if stripping.is_none()
                    && (duplicate
                        || (depth == 1 && name == b"material")
                        || (depth == 2 && top_child == b"link" && name == b"visual"))
                {
                    if self_closing {
                        out.visual_spans.push((start, end));
                    } else {
                        stripping = Some((start, depth));
                    }
                }
                if depth == 1 {
                    top_tag = &b[start..end];
                    seen_children.clear();
                }
                if !self_closing {
                    if depth == 1 {
                        top_child = name;
                    }
                    depth += 1;
                    if depth > limits.max_depth {
                        return Err(exceeded("max_depth", depth, limits.max_depth));
                    }
                }
            }
            end
        };
        match next {
            Some(n) => i = n,
            None => break,
        }
    }
    Ok(out)
}

/// The text without the given (sorted, disjoint) byte ranges.
pub(crate) fn without_spans<'a>(
    text: &'a str,
    spans: &[(usize, usize)],
) -> std::borrow::Cow<'a, str> {
    if spans.is_empty() {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut kept = String::with_capacity(text.len());
    let mut at = 0;
    for &(from, to) in spans {
        kept.push_str(&text[at..from]);
        at = to;
    }
    kept.push_str(&text[at..]);
    std::borrow::Cow::Owned(kept)
}

fn memchr(needle: u8, hay: &[u8]) -> Option<usize> {
    hay.iter().position(|&c| c == needle)
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// One past the `>` that closes the tag starting at `start`, honouring quoted attributes.
fn tag_end(b: &[u8], start: usize) -> Option<usize> {
    let mut quote = None;
    for (k, &c) in b[start + 1..].iter().enumerate() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == b'"' || c == b'\'' => quote = Some(c),
            None if c == b'>' => return Some(start + 1 + k + 1),
            None => {}
        }
    }
    None
}

/// One past the end of `<!DOCTYPE ...>` or another declaration, with its `[...]` subset.
fn skip_declaration(b: &[u8], start: usize) -> Option<usize> {
    let mut brackets = 0usize;
    let mut quote = None;
    for (k, &c) in b[start + 2..].iter().enumerate() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                b'"' | b'\'' => quote = Some(c),
                b'[' => brackets += 1,
                b']' => brackets = brackets.saturating_sub(1),
                b'>' if brackets == 0 => return Some(start + 2 + k + 1),
                _ => {}
            },
        }
    }
    None
}

/// The value of attribute `name` in a start tag's bytes (`<joint name="j" ...>`), entities
/// left as written.
fn attribute(tag: &[u8], name: &[u8]) -> Option<String> {
    let mut i = 1 + tag_name(&tag[1..]).len() + 1;
    while i < tag.len() {
        while i < tag.len() && tag[i].is_ascii_whitespace() {
            i += 1;
        }
        let key_start = i;
        while i < tag.len() && !(tag[i] == b'=' || tag[i].is_ascii_whitespace() || tag[i] == b'>') {
            i += 1;
        }
        let key = &tag[key_start..i];
        while i < tag.len() && (tag[i].is_ascii_whitespace() || tag[i] == b'=') {
            i += 1;
        }
        let quote = *tag.get(i)?;
        if quote != b'"' && quote != b'\'' {
            return None;
        }
        let value_start = i + 1;
        let len = tag[value_start..].iter().position(|&c| c == quote)?;
        if key == name {
            return Some(
                String::from_utf8_lossy(&tag[value_start..value_start + len]).into_owned(),
            );
        }
        i = value_start + len + 1;
    }
    None
}

/// The element name of a start tag's bytes (after `<`, up to and including `>`).
fn tag_name(tag: &[u8]) -> &[u8] {
    let end = tag
        .iter()
        .position(|&c| c.is_ascii_whitespace() || c == b'/' || c == b'>')
        .unwrap_or(tag.len());
    &tag[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scan_counts_depth_and_elements_and_skips_markup_that_is_not_a_tag() {
        let text = "<?xml version='1.0'?><!DOCTYPE robot [<!ELEMENT a (b)>]><!-- <x><y><z> -->\
                    <robot name='r'><link name='a>b'><![CDATA[<q><q>]]><inertial/></link></robot>";
        let tight = UrdfLimits {
            max_depth: 2,
            max_elements: 3,
            ..UrdfLimits::default()
        };
        assert!(scan(text, &tight).is_ok());
        let err = scan(
            text,
            &UrdfLimits {
                max_depth: 1,
                ..tight
            },
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                KinematicsError::UrdfLimitExceeded {
                    limit: "max_depth",
                    value: 2,
                    max: 1,
                    ..
                }
            ),
            "{err}"
        );
        let err = scan(
            text,
            &UrdfLimits {
                max_elements: 2,
                ..tight
            },
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                KinematicsError::UrdfLimitExceeded {
                    limit: "max_elements",
                    ..
                }
            ),
            "{err}"
        );
        let err = scan(
            text,
            &UrdfLimits {
                max_bytes: 10,
                ..tight
            },
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                KinematicsError::UrdfLimitExceeded {
                    limit: "max_bytes",
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn a_joints_second_origin_is_cut_out_with_a_warning_and_entities_are_refused() {
        let text = "<robot name='r'><link name='a'/><link name='b'/>\
                    <joint name=\"j 1\" type='fixed'><origin xyz='1 0 0'/><origin xyz='2 0 0'>\
                    </origin><parent link='a'/><child link='b'/></joint></robot>";
        let s = scan(text, &UrdfLimits::default()).unwrap();
        assert_eq!(
            without_spans(text, &s.visual_spans),
            "<robot name='r'><link name='a'/><link name='b'/><joint name=\"j 1\" type='fixed'>\
             <origin xyz='1 0 0'/><parent link='a'/><child link='b'/></joint></robot>"
        );
        assert_eq!(
            s.warnings,
            [crate::UrdfWarning::DuplicateElement {
                joint: "j 1".into(),
                element: "origin".into()
            }]
        );
        // Two joints with one origin each: nothing to drop.
        let two = "<robot name='r'><joint name='a'><origin/></joint><joint name='b'><origin/>\
                   </joint></robot>";
        assert!(scan(two, &UrdfLimits::default())
            .unwrap()
            .warnings
            .is_empty());
        let laughs = "<?xml version='1.0'?><!DOCTYPE r [<!ENTITY a 'aa'><!ENTITY b '&a;&a;'>]>\
                      <robot name='&b;'/>";
        let err = scan(laughs, &UrdfLimits::default()).unwrap_err();
        assert!(err.to_string().contains("<!ENTITY"), "{err}");
    }

    #[test]
    fn visual_elements_and_materials_are_cut_out() {
        let text = "<robot name='r'><material name='m'><texture/></material>\
                    <link name='a'><visual><geometry><mesh/></geometry></visual><visual/>\
                    <collision/></link></robot>";
        let s = scan(text, &UrdfLimits::default()).unwrap();
        assert_eq!(
            without_spans(text, &s.visual_spans),
            "<robot name='r'><link name='a'><collision/></link></robot>"
        );
    }
}
