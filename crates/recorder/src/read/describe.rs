//! A recording's summary for people ([`Recording::describe`]) and for scripts
//! ([`Recording::summary_json`]): what `tactile-grasp inspect` prints.

use std::fmt::Write as _;

use super::recording::{Clock, Recording};

impl Recording {
    /// A human-readable summary: topics with schema, encoding, count, rate and time range;
    /// metadata (long values shortened); truncation. This is what `tactile-grasp inspect`
    /// prints ([`summary_json`](Self::summary_json) is the machine form).
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "recording {}", self.path.display());
        let _ = writeln!(
            s,
            "  written by {}",
            if self.library.is_empty() {
                "?"
            } else {
                &self.library
            }
        );
        let clock = self.clock();
        // Wall-clock stamps are shown from the first message, with its UTC date.
        let origin = match clock {
            Clock::Wall => self.time_range_ns().map_or(0, |(a, _)| a),
            _ => 0,
        };
        let secs = |t: u64| (t.saturating_sub(origin)) as f64 * 1e-9;
        match self.time_range_ns() {
            Some((a, b)) => {
                let what = match clock {
                    Clock::Simulation => "simulation time".to_string(),
                    Clock::Wall => format!("wall-clock time from {} UTC", utc(a)),
                    Clock::Relative => "log time".to_string(),
                };
                let _ = writeln!(
                    s,
                    "  {} messages, {what}: {:.3} s .. {:.3} s ({:.3} s)",
                    self.message_count(),
                    secs(a),
                    secs(b),
                    (b - a) as f64 * 1e-9
                );
            }
            None => {
                let _ = writeln!(s, "  no messages");
            }
        }
        match &self.truncated {
            None => {
                let _ = writeln!(s, "  complete (summary and footer present)");
            }
            Some(t) => {
                let _ = writeln!(
                    s,
                    "  TRUNCATED after {} bytes{}: {}",
                    t.bytes_read,
                    if t.after_data_end {
                        " (in the summary: no message lost)"
                    } else {
                        " (the writer did not finish: killed or crashed; `mcap recover` rewrites it)"
                    },
                    t.reason
                );
            }
        }
        self.write_topics(&mut s, &secs);
        for (name, entries) in &self.metadata {
            let _ = writeln!(s, "  metadata {name}:");
            for (k, v) in entries {
                let _ = writeln!(s, "    {k} = {}", one_line(v));
            }
        }
        s
    }

    /// The topic table of [`describe`](Self::describe), times in seconds by `secs`.
    fn write_topics(&self, s: &mut String, secs: &dyn Fn(u64) -> f64) {
        let _ = writeln!(s, "  topics:");
        let width = self.topics.keys().map(|t| t.len()).max().unwrap_or(0);
        let schema_width = self
            .topics
            .values()
            .map(|d| d.info.schema_name.len())
            .max()
            .unwrap_or(0)
            .max(6);
        for (topic, d) in &self.topics {
            let i = &d.info;
            let rate = i
                .rate_hz()
                .map(|r| format!("{r:8.1} Hz"))
                .unwrap_or_else(|| "       - Hz".into());
            let range = i
                .time_range_ns
                .map(|(a, b)| format!("{:.3} .. {:.3} s", secs(a), secs(b)))
                .unwrap_or_default();
            let readable = if i.decodable { "" } else { "  (not decodable)" };
            let _ = writeln!(
                s,
                "    {topic:width$}  {:schema_width$}  {:5} {:>8} msgs {rate}  {range}{readable}",
                if i.schema_name.is_empty() {
                    "-"
                } else {
                    i.schema_name.as_str()
                },
                i.message_encoding,
                i.count
            );
        }
    }

    /// The summary as JSON (`tactile-grasp inspect --json`): path, library, clock, time range,
    /// truncation, and per topic its schema, encodings, count, rate, time range, whether it is
    /// decodable, channel metadata; the metadata records in full.
    pub fn summary_json(&self) -> serde_json::Value {
        let topics: serde_json::Map<String, serde_json::Value> = self
            .topics
            .iter()
            .map(|(t, d)| {
                let i = &d.info;
                (
                    t.clone(),
                    serde_json::json!({
                        "schema_name": i.schema_name,
                        "schema_encoding": i.schema_encoding,
                        "message_encoding": i.message_encoding,
                        "count": i.count,
                        "rate_hz": i.rate_hz(),
                        "time_range_ns": i.time_range_ns.map(|(a, b)| [a, b]),
                        "decodable": i.decodable,
                        "channel_metadata": i.channel_metadata,
                    }),
                )
            })
            .collect();
        serde_json::json!({
            "path": self.path.display().to_string(),
            "library": self.library,
            "clock": self.clock().name(),
            "messages": self.message_count(),
            "time_range_ns": self.time_range_ns().map(|(a, b)| [a, b]),
            "truncated": self.truncated.as_ref().map(|t| serde_json::json!({
                "reason": t.reason,
                "bytes_read": t.bytes_read,
                "after_data_end": t.after_data_end,
            })),
            "topics": topics,
            "metadata": self.metadata,
        })
    }
}

/// A metadata value on one line: short single-line values as they are; a multi-line value
/// (TOML parameters) or a long one (a configuration dump) by its size, pointing to `--json`.
fn one_line(v: &str) -> String {
    let lines = v.lines().count();
    if lines > 1 {
        format!("({lines} lines; `inspect --json` shows them)")
    } else if v.chars().count() > 80 {
        format!(
            "({} characters; `inspect --json` shows it)",
            v.chars().count()
        )
    } else {
        v.to_string()
    }
}

/// `YYYY-MM-DD hh:mm:ss.sss` of a UNIX time in ns (proleptic Gregorian, UTC).
fn utc(t_ns: u64) -> String {
    let secs = t_ns / 1_000_000_000;
    let ms = (t_ns % 1_000_000_000) / 1_000_000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}.{ms:03}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00.000");
        // 2024-02-29 12:34:56.789 UTC
        assert_eq!(utc(1_709_210_096_789_000_000), "2024-02-29 12:34:56.789");
    }
}
