//! Bounded, position-reporting checks of URDF text before urdf-rs sees it:
//! size, nesting depth and element count limits (so no input can exhaust the
//! stack or memory), well-formedness, and the numbers and references of the
//! elements padgrip reads, each reported with its line, column and the
//! element it belongs to. Limits are documented in `docs/robot-config.md`.

use quick_xml::events::{BytesStart, Event};

/// Largest URDF file read, bytes (a full humanoid with inline collision
/// primitives is ~100 KB).
pub const MAX_BYTES: usize = 4 << 20;
/// Deepest element nesting accepted (URDF needs ~6; Gazebo extensions ~8).
pub const MAX_DEPTH: usize = 64;
/// Most elements accepted in one file.
pub const MAX_ELEMENTS: usize = 200_000;
/// Most links (and so joints) in one model.
pub const MAX_LINKS: usize = 2_000;

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut off = offset.min(text.len());
    while !text.is_char_boundary(off) {
        off -= 1;
    }
    let before = &text[..off];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// [`line_col`] for offsets visited in increasing order: each call scans
/// only the text since the previous one (every element's position is taken,
/// so recomputing from the start was quadratic in the file's size).
#[derive(Default)]
struct Lines {
    /// Byte offset (a char boundary), its 1-based line, the byte offset
    /// where that line starts and the chars between the two.
    off: usize,
    line: usize,
    line_start: usize,
    col_chars: usize,
}

impl Lines {
    fn line_col(&mut self, text: &str, offset: usize) -> (usize, usize) {
        let mut off = offset.min(text.len());
        while !text.is_char_boundary(off) {
            off -= 1;
        }
        if self.line == 0 || off < self.off {
            *self = Lines {
                off: 0,
                line: 1,
                line_start: 0,
                col_chars: 0,
            };
        }
        let gap = &text[self.off..off];
        match gap.rfind('\n') {
            Some(last) => {
                self.line += gap.bytes().filter(|&b| b == b'\n').count();
                self.line_start = self.off + last + 1;
                self.col_chars = text[self.line_start..off].chars().count();
            }
            None => self.col_chars += gap.chars().count(),
        }
        self.off = off;
        (self.line, self.col_chars + 1)
    }
}

/// The checks; the error starts with `line L, column C:`.
pub fn check(text: &str) -> Result<(), String> {
    if text.len() > MAX_BYTES {
        return Err(format!(
            "file is {} bytes, above the limit of {MAX_BYTES} bytes",
            text.len()
        ));
    }
    let mut reader = quick_xml::Reader::from_str(text);
    let mut scan = Scan {
        text,
        lines: Lines::default(),
        stack: Vec::new(),
        owner: None,
        elements: 0,
        links: 0,
    };
    loop {
        let before = reader.buffer_position() as usize;
        let ev = match reader.read_event() {
            Ok(ev) => ev,
            Err(e) => {
                let off = (reader.error_position() as usize)
                    .max(before)
                    .min(text.len());
                return Err(format!("{}: {e}", scan.at(off)));
            }
        };
        match ev {
            Event::Start(ref e) | Event::Empty(ref e) => {
                scan.start(e, matches!(ev, Event::Empty(_)), before)?;
            }
            Event::End(_) => {
                let name = scan.stack.pop().unwrap_or_default();
                let in_robot = scan.in_robot();
                close(&mut scan.owner, &name, in_robot)?;
            }
            Event::Eof => return scan.eof(),
            _ => {}
        }
    }
}

/// The state of [`check`]'s pass over the elements.
struct Scan<'a> {
    text: &'a str,
    /// Where the last position was, so that positions further on are found
    /// by scanning only the text in between.
    lines: Lines,
    /// Names of the open elements, outermost first.
    stack: Vec<String>,
    /// The joint or link being read, its `(parent, child)` presence, and
    /// where it started.
    owner: Option<Owner>,
    elements: usize,
    links: usize,
}

impl Scan<'_> {
    /// `line L, column C` of a byte offset.
    fn at(&mut self, off: usize) -> String {
        let (l, c) = self.lines.line_col(self.text, off);
        format!("line {l}, column {c}")
    }

    /// Whether the open element is `<robot>` at the top.
    fn in_robot(&self) -> bool {
        self.stack.len() == 1 && self.stack[0] == "robot"
    }

    /// An element starts at byte `before` (`empty`: `<e/>`, it ends too).
    fn start(&mut self, e: &BytesStart, empty: bool, before: usize) -> Result<(), String> {
        self.elements += 1;
        if self.elements > MAX_ELEMENTS {
            return Err(format!(
                "{}: more than {MAX_ELEMENTS} elements",
                self.at(before)
            ));
        }
        let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        if self.stack.len() + 1 > MAX_DEPTH {
            return Err(format!(
                "{}: elements nested more than {MAX_DEPTH} deep",
                self.at(before)
            ));
        }
        let place = self.at(before);
        let in_robot = self.in_robot();
        if in_robot && (name == "link" || name == "joint") {
            if name == "link" {
                self.links += 1;
                if self.links > MAX_LINKS {
                    return Err(format!("{place}: more than {MAX_LINKS} links"));
                }
            }
            let id = attr(e, "name").unwrap_or_default();
            if id.is_empty() {
                return Err(format!("{place}: <{name}> without a name attribute"));
            }
            self.owner = Some(Owner {
                kind: if name == "link" { "link" } else { "joint" },
                name: id,
                place: place.clone(),
                parent: false,
                child: false,
            });
        } else if let Some(o) = self.owner.as_mut() {
            let path: Vec<&str> = self.stack[2..].iter().map(String::as_str).collect();
            check_element(o, &path, &name, e)
                .map_err(|m| format!("{place}: {} `{}`: <{name}> {m}", o.kind, o.name))?;
        }
        if empty {
            close(&mut self.owner, &name, in_robot)?;
        } else {
            self.stack.push(name);
        }
        Ok(())
    }

    /// The end of the text: every element closed.
    fn eof(&mut self) -> Result<(), String> {
        if self.stack.is_empty() {
            Ok(())
        } else {
            let place = self.at(self.text.len());
            Err(format!(
                "{place}: unexpected end of file ({} element(s) not closed)",
                self.stack.len()
            ))
        }
    }
}

struct Owner {
    kind: &'static str,
    name: String,
    place: String,
    parent: bool,
    child: bool,
}

/// At the end of a `<joint>` directly under `<robot>`: its `<parent>` and
/// `<child>` must have been given.
fn close(owner: &mut Option<Owner>, name: &str, in_robot: bool) -> Result<(), String> {
    if !(in_robot && (name == "link" || name == "joint")) {
        return Ok(());
    }
    if let Some(o) = owner.take()
        && o.kind == "joint"
    {
        for (has, what) in [(o.parent, "parent"), (o.child, "child")] {
            if !has {
                return Err(format!(
                    "{}: joint `{}` has no <{what} link=\"...\"/>",
                    o.place, o.name
                ));
            }
        }
    }
    Ok(())
}

fn attr(e: &BytesStart, key: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.local_name().as_ref() == key.as_bytes())
        .map(|a| {
            a.unescape_value()
                .map(|v| v.into_owned())
                .unwrap_or_else(|_| String::from_utf8_lossy(&a.value).into_owned())
        })
}

/// `n` whitespace-separated finite numbers.
fn numbers(value: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Vec<&str> = value.split_whitespace().collect();
    if v.len() != n {
        return Err(format!("needs {n} numbers, got \"{value}\""));
    }
    v.iter()
        .map(|s| match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(format!("\"{s}\" is not a finite number")),
            Err(_) => Err(format!("\"{s}\" is not a number")),
        })
        .collect()
}

/// Check one attribute if present: `n` finite numbers, each satisfying
/// `ok` (described by `expected`).
fn numeric(
    e: &BytesStart,
    key: &str,
    n: usize,
    ok: fn(f64) -> bool,
    expected: &str,
) -> Result<(), String> {
    let Some(v) = attr(e, key) else {
        return Ok(());
    };
    let xs = numbers(&v, n).map_err(|m| format!("{key}: {m}"))?;
    if let Some(x) = xs.iter().find(|x| !ok(**x)) {
        return Err(format!("{key}: {x} must be {expected}"));
    }
    Ok(())
}

fn any(_: f64) -> bool {
    true
}
fn positive(x: f64) -> bool {
    x > 0.0
}
fn non_negative(x: f64) -> bool {
    x >= 0.0
}

/// Elements inside a link or joint; `path` is the chain of elements between
/// the link/joint and this one.
fn check_element(o: &mut Owner, path: &[&str], name: &str, e: &BytesStart) -> Result<(), String> {
    let under = |p: &[&str]| path == p;
    match (o.kind, name) {
        ("joint", "parent" | "child") if path.is_empty() => {
            if attr(e, "link").is_none_or(|l| l.is_empty()) {
                return Err("needs a link attribute".into());
            }
            if name == "parent" {
                o.parent = true;
            } else {
                o.child = true;
            }
        }
        ("joint", "origin") if path.is_empty() => origin(e)?,
        ("joint", "axis") if path.is_empty() => numeric(e, "xyz", 3, any, "finite")?,
        ("joint", "limit") if path.is_empty() => {
            for k in ["lower", "upper"] {
                numeric(e, k, 1, any, "finite")?;
            }
            for k in ["effort", "velocity"] {
                numeric(e, k, 1, non_negative, ">= 0")?;
            }
        }
        ("link", "origin")
            if under(&["inertial"]) || under(&["visual"]) || under(&["collision"]) =>
        {
            origin(e)?
        }
        ("link", "mass") if under(&["inertial"]) => {
            if attr(e, "value").is_none() {
                return Err("needs a value attribute".into());
            }
            numeric(e, "value", 1, positive, "> 0 kg")?
        }
        ("link", "inertia") if under(&["inertial"]) => {
            for k in ["ixx", "iyy", "izz"] {
                numeric(e, k, 1, non_negative, ">= 0 kg·m²")?;
            }
            for k in ["ixy", "ixz", "iyz"] {
                numeric(e, k, 1, any, "finite")?;
            }
        }
        ("link", "box") if under(&["collision", "geometry"]) || under(&["visual", "geometry"]) => {
            numeric(e, "size", 3, positive, "> 0 m")?
        }
        ("link", "cylinder" | "capsule" | "sphere")
            if under(&["collision", "geometry"]) || under(&["visual", "geometry"]) =>
        {
            numeric(e, "radius", 1, positive, "> 0 m")?;
            numeric(e, "length", 1, positive, "> 0 m")?;
        }
        _ => {}
    }
    Ok(())
}

fn origin(e: &BytesStart) -> Result<(), String> {
    numeric(e, "xyz", 3, any, "finite")?;
    numeric(e, "rpy", 3, any, "finite")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incremental_positions_equal_line_col() {
        // Multi-byte chars, empty lines, CRLF, offsets inside a char, and
        // offsets going back (a fresh scan).
        let text = "<robot name=\"ä\">\n\n  <link name=\"µ→x\"/>\r\n<joint/> é\n";
        let mut lines = Lines::default();
        let mut offsets: Vec<usize> = (0..=text.len() + 2).collect();
        offsets.extend([5, 3, 40, 0, 17]);
        for off in offsets {
            assert_eq!(
                lines.line_col(text, off),
                line_col(text, off),
                "offset {off}"
            );
        }
    }
}
