//! `<default>` classes: each class holds attribute values per element kind (`joint`, `geom`,
//! `site`, `position`, `motor`, `tendon`, …), inherited from its enclosing class and
//! overridden by its own. The unnamed root class is `main`.
//!
//! An element takes its class's values, then its own: the class is its `class` attribute, else
//! the `childclass` of the nearest enclosing body that has one, else `main`. Defaults of
//! element kinds the importer does not read (materials, cameras, lights, …) are kept and
//! never used.

use std::collections::{BTreeMap, HashMap};

use super::xml::Element;
use super::MjcfError;

/// Attribute values of one element kind in one class.
pub(super) type AttrMap = BTreeMap<String, String>;

/// Every class, flattened (inherited values already merged).
#[derive(Debug)]
pub(super) struct Defaults {
    classes: HashMap<String, HashMap<String, AttrMap>>,
}

/// The name of the root class.
pub(super) const MAIN: &str = "main";

impl Defaults {
    /// The classes of the document's `<default>` elements (top level, possibly several).
    pub fn read(roots: &[&Element]) -> Result<Self, MjcfError> {
        let mut d = Defaults {
            classes: HashMap::from([(MAIN.to_string(), HashMap::new())]),
        };
        for root in roots {
            let name = root.attr("class").unwrap_or(MAIN).to_string();
            let inherited = d.classes.get(MAIN).cloned().unwrap_or_default();
            d.add_class(root, name, inherited, true)?;
        }
        Ok(d)
    }

    fn add_class(
        &mut self,
        el: &Element,
        name: String,
        mut values: HashMap<String, AttrMap>,
        top: bool,
    ) -> Result<(), MjcfError> {
        if let Some((k, _)) = el.attrs.iter().find(|(k, _)| k != "class") {
            return Err(MjcfError::UnsupportedAttribute {
                element: "default".into(),
                attribute: k.clone(),
                line: el.line,
            });
        }
        let mut nested = Vec::new();
        for child in &el.children {
            if child.name == "default" {
                nested.push(child);
                continue;
            }
            let map = values.entry(child.name.clone()).or_default();
            for (k, v) in &child.attrs {
                if k == "class" || k == "name" {
                    return Err(MjcfError::InvalidValue {
                        element: child.name.clone(),
                        attribute: k.clone(),
                        value: v.clone(),
                        line: child.line,
                        reason: "not allowed inside <default>".into(),
                    });
                }
                map.insert(k.clone(), v.clone());
            }
        }
        if !(top && name == MAIN) && self.classes.contains_key(&name) {
            return Err(MjcfError::Structure {
                line: el.line,
                message: format!("<default class=\"{name}\"> is defined twice"),
            });
        }
        self.classes.insert(name, values.clone());
        for child in nested {
            let Some(class) = child.attr("class") else {
                return Err(MjcfError::Structure {
                    line: child.line,
                    message: "a nested <default> needs a class attribute".into(),
                });
            };
            self.add_class(child, class.to_string(), values.clone(), false)?;
        }
        Ok(())
    }

    /// The values class `class` gives elements of kind `kind` (`element` and `line` name the
    /// element that asks, for the error on an unknown class).
    pub fn get(
        &self,
        class: &str,
        kind: &str,
        element: &Element,
    ) -> Result<Option<&AttrMap>, MjcfError> {
        match self.classes.get(class) {
            Some(kinds) => Ok(kinds.get(kind)),
            None => Err(MjcfError::UnknownClass {
                class: class.to_string(),
                element: element.name.clone(),
                line: element.line,
            }),
        }
    }

    /// The class an element uses: its own `class`, else `childclass` in effect.
    pub fn class_of<'a>(element: &'a Element, childclass: &'a str) -> &'a str {
        element.attr("class").unwrap_or(childclass)
    }

    /// Whether a class exists.
    pub fn has(&self, class: &str) -> bool {
        self.classes.contains_key(class)
    }
}
