//! A small element tree read with quick-xml, every element tagged with its line, and typed
//! attribute readers whose errors name the element, the attribute and the line.

use std::collections::BTreeMap;

use quick_xml::events::{BytesStart, Event};

use super::MjcfError;

/// Deepest element nesting accepted (the body tree is walked recursively).
pub const MAX_MJCF_DEPTH: usize = 256;

/// One XML element: its tag, attributes in file order, child elements and 1-based line.
#[derive(Clone, Debug)]
pub(super) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    pub line: usize,
}

impl Element {
    /// The attribute as written on the element itself.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Parses a whole document into its root element.
pub(super) fn parse(text: &str) -> Result<Element, MjcfError> {
    let line_starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let line_of = |offset: usize| line_starts.partition_point(|&s| s <= offset).max(1);
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let before = reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| MjcfError::Xml {
            line: line_of(reader.error_position() as usize),
            message: e.to_string(),
        })?;
        // The event starts at the first non-blank byte after the previous one ended.
        let start = before
            + text
                .get(before..)
                .map_or(0, |rest| rest.len() - rest.trim_start().len());
        let line = line_of(start);
        match event {
            Event::Start(e) => {
                if stack.len() >= MAX_MJCF_DEPTH {
                    return Err(MjcfError::Xml {
                        line,
                        message: format!("elements nested more than {MAX_MJCF_DEPTH} deep"),
                    });
                }
                stack.push(element(&e, line)?);
            }
            Event::Empty(e) => {
                let el = element(&e, line)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => set_root(&mut root, el)?,
                }
            }
            Event::End(_) => {
                let Some(done) = stack.pop() else {
                    return Err(MjcfError::Xml {
                        line,
                        message: "closing tag without an opening one".into(),
                    });
                };
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => set_root(&mut root, done)?,
                }
            }
            Event::Eof => break,
            // Text (MJCF has none that matters), comments, declarations, CDATA.
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return Err(MjcfError::Xml {
            line: line_of(text.len()),
            message: format!(
                "unexpected end of file: <{}> (line {}) is not closed",
                open.name, open.line
            ),
        });
    }
    root.ok_or(MjcfError::Xml {
        line: 1,
        message: "no root element".into(),
    })
}

fn set_root(root: &mut Option<Element>, el: Element) -> Result<(), MjcfError> {
    if root.is_some() {
        return Err(MjcfError::Xml {
            line: el.line,
            message: format!("a second root element <{}>", el.name),
        });
    }
    *root = Some(el);
    Ok(())
}

fn element(e: &BytesStart<'_>, line: usize) -> Result<Element, MjcfError> {
    let xml_error = |message: String| MjcfError::Xml { line, message };
    let name = std::str::from_utf8(e.name().as_ref())
        .map_err(|_| xml_error("element name is not UTF-8".into()))?
        .to_string();
    let mut attrs: Vec<(String, String)> = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|err| xml_error(format!("<{name}>: {err}")))?;
        let key = std::str::from_utf8(a.key.as_ref())
            .map_err(|_| xml_error(format!("<{name}>: attribute name is not UTF-8")))?
            .to_string();
        let value = a
            .unescape_value()
            .map_err(|err| xml_error(format!("<{name} {key}>: {err}")))?
            .into_owned();
        if attrs.iter().any(|(k, _)| *k == key) {
            return Err(xml_error(format!(
                "<{name}>: attribute `{key}` given twice"
            )));
        }
        attrs.push((key, value));
    }
    Ok(Element {
        name,
        attrs,
        children: Vec::new(),
        line,
    })
}

/// The attributes an element ends up with (its default class's, then its own), with readers
/// that check them. Every attribute read is marked; [`Attrs::finish`] rejects the rest unless
/// listed as ignored.
pub(super) struct Attrs {
    pub element: String,
    pub line: usize,
    values: BTreeMap<String, String>,
    read: std::cell::RefCell<Vec<String>>,
}

impl Attrs {
    /// `defaults` first, then the element's own attributes over them.
    pub fn new(el: &Element, defaults: Option<&BTreeMap<String, String>>) -> Self {
        let mut values = defaults.cloned().unwrap_or_default();
        for (k, v) in &el.attrs {
            values.insert(k.clone(), v.clone());
        }
        Self {
            element: el.name.clone(),
            line: el.line,
            values,
            read: Default::default(),
        }
    }

    /// The raw value (marked as read).
    pub fn str(&self, key: &str) -> Option<&str> {
        self.read.borrow_mut().push(key.to_string());
        self.values.get(key).map(String::as_str)
    }

    /// An error about attribute `key` of this element.
    pub fn invalid(&self, key: &str, reason: impl Into<String>) -> MjcfError {
        MjcfError::InvalidValue {
            element: self.element.clone(),
            attribute: key.to_string(),
            value: self.values.get(key).cloned().unwrap_or_default(),
            line: self.line,
            reason: reason.into(),
        }
    }

    /// A list of finite numbers.
    pub fn floats(&self, key: &str) -> Result<Option<Vec<f64>>, MjcfError> {
        let Some(text) = self.str(key) else {
            return Ok(None);
        };
        text.split_ascii_whitespace()
            .map(|t| match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(self.invalid(key, format!("`{t}` is not a finite number"))),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// Exactly `N` numbers.
    pub fn array<const N: usize>(&self, key: &str) -> Result<Option<[f64; N]>, MjcfError> {
        match self.floats(key)? {
            None => Ok(None),
            Some(v) => {
                v.as_slice().try_into().map(Some).map_err(|_| {
                    self.invalid(key, format!("expected {N} numbers, got {}", v.len()))
                })
            }
        }
    }

    /// Between `min` and `max` numbers.
    pub fn list(&self, key: &str, min: usize, max: usize) -> Result<Option<Vec<f64>>, MjcfError> {
        match self.floats(key)? {
            Some(v) if v.len() < min || v.len() > max => Err(self.invalid(
                key,
                format!("expected {min} to {max} numbers, got {}", v.len()),
            )),
            other => Ok(other),
        }
    }

    /// One number.
    pub fn float(&self, key: &str) -> Result<Option<f64>, MjcfError> {
        Ok(self.array::<1>(key)?.map(|[v]| v))
    }

    /// One number ≥ 0.
    pub fn non_negative(&self, key: &str, default: f64) -> Result<f64, MjcfError> {
        match self.float(key)? {
            Some(v) if v < 0.0 => Err(self.invalid(key, "must be >= 0")),
            Some(v) => Ok(v),
            None => Ok(default),
        }
    }

    /// An integer (MuJoCo's collision bit masks are C ints: the bit pattern is kept).
    pub fn int(&self, key: &str) -> Result<Option<i64>, MjcfError> {
        match self.str(key) {
            None => Ok(None),
            Some(t) => t
                .trim()
                .parse::<i64>()
                .map(Some)
                .map_err(|_| self.invalid(key, "expected an integer")),
        }
    }

    /// `true`/`false` (also `1`/`0`), or the third keyword `auto` as `None`.
    pub fn tristate(&self, key: &str) -> Result<Option<bool>, MjcfError> {
        match self.str(key).map(str::trim) {
            None | Some("auto") => Ok(None),
            Some("true" | "1") => Ok(Some(true)),
            Some("false" | "0") => Ok(Some(false)),
            Some(_) => Err(self.invalid(key, "expected true, false or auto")),
        }
    }

    /// One of `choices`.
    pub fn keyword(&self, key: &str, choices: &[&str]) -> Result<Option<String>, MjcfError> {
        match self.str(key).map(str::trim) {
            None => Ok(None),
            Some(v) if choices.contains(&v) => Ok(Some(v.to_string())),
            Some(_) => Err(self.invalid(key, format!("expected one of {}", choices.join(", ")))),
        }
    }

    /// Errors on any attribute neither read nor in `ignored` (attributes that do not change
    /// what the scene describes: visual ones, solver tuning; see the module docs).
    pub fn finish(&self, ignored: &[&str]) -> Result<(), MjcfError> {
        let read = self.read.borrow();
        match self
            .values
            .keys()
            .find(|k| !read.contains(k) && !ignored.contains(&k.as_str()))
        {
            Some(k) => Err(MjcfError::UnsupportedAttribute {
                element: self.element.clone(),
                attribute: k.clone(),
                line: self.line,
            }),
            None => Ok(()),
        }
    }
}

/// Attributes that only matter to rendering, bookkeeping or MuJoCo's solver: read nowhere and
/// never an error on any element.
pub(super) const IGNORED_EVERYWHERE: &[&str] = &[
    "rgba",
    "material",
    "group",
    "user",
    "solref",
    "solimp",
    "solmix",
    "margin",
    "gap",
    "condim",
    "priority",
    "solreflimit",
    "solimplimit",
    "solreffriction",
    "solimpfriction",
    "width",
];
