//! Every cross-reference of the documentation resolves: relative Markdown links and images in
//! README.md, CHANGELOG.md, docs/**/*.md, policies/README.md and python/README.md point at files
//! that exist, and an anchor into a Markdown file names one of its headings (GitHub's slugs).
//! http(s) and mailto links are not followed. Fenced code blocks and inline code are skipped.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown files whose links are checked.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = [
        "README.md",
        "CHANGELOG.md",
        "policies/README.md",
        "python/README.md",
    ]
    .iter()
    .map(|f| root.join(f))
    .filter(|p| p.is_file())
    .collect();
    let mut stack = vec![root.join("docs")];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// Lines outside fenced code blocks, with inline code spans blanked out, numbered from 1.
fn prose_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(marker) = &fence {
            if trimmed.starts_with(marker.as_str()) {
                fence = None;
            }
            continue;
        }
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            let ch = trimmed.chars().next().unwrap_or('`');
            let n = trimmed.chars().take_while(|&c| c == ch).count();
            fence = Some(std::iter::repeat_n(ch, n).collect());
            continue;
        }
        out.push((i + 1, blank_code_spans(line)));
    }
    out
}

/// Replaces inline code spans (`` `…` ``, any run length) by spaces, keeping link syntax outside
/// them intact. An unmatched backtick run is kept as text.
fn blank_code_spans(line: &str) -> String {
    let chars: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '`' {
            let run = chars[i..].iter().take_while(|&&c| c == '`').count();
            let mut j = i + run;
            let mut closed = None;
            while j < chars.len() {
                if chars[j] == '`' {
                    let r = chars[j..].iter().take_while(|&&c| c == '`').count();
                    if r == run {
                        closed = Some(j + r);
                        break;
                    }
                    j += r;
                } else {
                    j += 1;
                }
            }
            match closed {
                Some(end) => {
                    out.extend(std::iter::repeat_n(' ', end - i));
                    i = end;
                }
                None => {
                    out.extend(&chars[i..i + run]);
                    i += run;
                }
            }
        } else {
            out.push(chars[i]);
            i += 1;
        }
    }
    out
}

/// Targets of `[text](target)` and `![alt](target)` on one line (the text may hold code spans,
/// already blanked, and nested brackets). A title after the target (`"…"`) is dropped.
fn link_targets(line: &str) -> Vec<String> {
    let chars: Vec<char> = line.chars().collect();
    let mut targets = Vec::new();
    let mut i = 0;
    while i + 1 < chars.len() {
        if chars[i] == ']' && chars[i + 1] == '(' {
            // The link text must open somewhere before on the line.
            if !chars[..i].contains(&'[') {
                i += 1;
                continue;
            }
            let mut depth = 1;
            let mut j = i + 2;
            while j < chars.len() {
                match chars[j] {
                    '(' => depth += 1,
                    ')' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
            if j < chars.len() {
                let inner: String = chars[i + 2..j].iter().collect();
                let target = inner.trim();
                let target = target
                    .strip_prefix('<')
                    .and_then(|t| t.strip_suffix('>'))
                    .unwrap_or(target.split_whitespace().next().unwrap_or(""));
                if !target.is_empty() {
                    targets.push(target.to_string());
                }
                i = j;
            }
        }
        i += 1;
    }
    targets
}

/// GitHub's heading anchor: lower case, punctuation dropped (letters, digits, `-`, `_` and
/// spaces kept), spaces to hyphens; repeated slugs get `-1`, `-2`, ….
fn slug(heading: &str) -> String {
    let mut s = String::new();
    for c in heading.trim().chars() {
        if c.is_alphanumeric() || c == '-' || c == '_' {
            s.extend(c.to_lowercase());
        } else if c == ' ' {
            s.push('-');
        }
    }
    s
}

/// Every anchor a Markdown file's headings define.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    let mut fence = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("```") || t.starts_with("~~~") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        let hashes = t.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && t[hashes..].starts_with(' ') {
            let title = t[hashes..].trim().trim_end_matches('#').trim();
            // Emphasis and code markers are not part of the text GitHub slugs.
            let title: String = title.chars().filter(|&c| c != '`' && c != '*').collect();
            let base = slug(&title);
            let n = seen.entry(base.clone()).or_insert(0);
            let anchor = if *n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            };
            *n += 1;
            out.insert(anchor);
        }
    }
    out
}

/// Decodes `%20`-style escapes of a link target.
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn check_link(root: &Path, file: &Path, text: &str, target: &str) -> Result<(), String> {
    let lower = target.to_ascii_lowercase();
    if lower.starts_with("http://") || lower.starts_with("https://") || lower.starts_with("mailto:")
    {
        return Ok(());
    }
    if lower.contains("://") {
        return Err("links with another scheme are not allowed".into());
    }
    let (path_part, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let path_part = percent_decode(path_part);
    let resolved = if path_part.is_empty() {
        file.to_path_buf()
    } else if let Some(abs) = path_part.strip_prefix('/') {
        root.join(abs)
    } else {
        file.parent().unwrap_or(root).join(&path_part)
    };
    if !resolved.exists() {
        let shown = resolved.strip_prefix(root).unwrap_or(&resolved);
        return Err(format!("{} does not exist", shown.display()));
    }
    if let Some(anchor) = anchor {
        if anchor.is_empty() {
            return Ok(());
        }
        let is_md = resolved.extension().is_some_and(|e| e == "md");
        let is_dir_readme = resolved.is_dir() && resolved.join("README.md").is_file();
        if is_md || is_dir_readme {
            let md = if is_dir_readme {
                resolved.join("README.md")
            } else {
                resolved.clone()
            };
            let body = if md == file {
                text.to_string()
            } else {
                fs::read_to_string(&md).map_err(|e| format!("{}: {e}", md.display()))?
            };
            let anchor = percent_decode(anchor).to_lowercase();
            if !anchors(&body).contains(&anchor) {
                let shown = md.strip_prefix(root).unwrap_or(&md);
                return Err(format!(
                    "{} has no heading with the anchor #{anchor}",
                    shown.display()
                ));
            }
        }
    }
    Ok(())
}

#[test]
fn slugs_follow_github() {
    assert_eq!(
        slug("Task settings: presets, [task] tables, --set task.KEY"),
        "task-settings-presets-task-tables---set-taskkey"
    );
    assert_eq!(
        slug("EGAD-8 towards uniform SO(3), and the table (2026-12-15)"),
        "egad-8-towards-uniform-so3-and-the-table-2026-12-15"
    );
    let a = anchors("# A\n## A\n```\n# not a heading\n```\n### `code` *x*\n");
    assert!(
        a.contains("a") && a.contains("a-1") && a.contains("code-x"),
        "{a:?}"
    );
    assert!(!a.contains("not-a-heading"));
}

#[test]
fn link_parser_finds_links_and_images() {
    let line = blank_code_spans(
        "see [`tasks/README.md`](../tasks/README.md), ![img](figures/a.png \"t\") and `[x](no)`",
    );
    assert_eq!(
        link_targets(&line),
        vec!["../tasks/README.md", "figures/a.png"]
    );
    assert!(link_targets("f(x) and [0.6, π] (trained)").is_empty());
}

#[test]
fn every_relative_link_resolves() {
    let root = root();
    let files = documents(&root);
    assert!(
        files.iter().any(|f| f.ends_with("README.md")),
        "no README.md under {}",
        root.display()
    );
    let mut failures = Vec::new();
    let mut checked = 0;
    for file in &files {
        let text = fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for (line_no, line) in prose_lines(&text) {
            for target in link_targets(&line) {
                checked += 1;
                if let Err(why) = check_link(&root, file, &text, &target) {
                    let shown = file.strip_prefix(&root).unwrap_or(file);
                    failures.push(format!("{}:{line_no}: ({target}): {why}", shown.display()));
                }
            }
        }
    }
    assert!(checked > 0, "no links found in {} files", files.len());
    assert!(
        failures.is_empty(),
        "{} of {checked} documentation links do not resolve:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The support table of docs/robots.md names, per row, a test as `FILE::FUNCTION`: each must
/// exist (in `tests/` or `assets/tests/`), so the table cannot point at a test that is gone.
#[test]
fn the_support_table_names_tests_that_exist() {
    let root = root();
    let text = fs::read_to_string(root.join("docs/robots.md")).expect("docs/robots.md");
    let mut named = 0;
    for line in text
        .lines()
        .filter(|l| l.starts_with('|') && l.contains(".rs::"))
    {
        let cell = line
            .trim_end_matches('|')
            .rsplit('|')
            .next()
            .unwrap_or("")
            .trim();
        let reference = cell.trim_matches('`');
        let (file, function) = reference
            .split_once("::")
            .unwrap_or_else(|| panic!("bad test reference {reference:?}"));
        let source = ["tests", "assets/tests"]
            .iter()
            .map(|dir| root.join(dir).join(file))
            .find(|p| p.is_file())
            .unwrap_or_else(|| panic!("{file} (named in docs/robots.md) not found"));
        let body = fs::read_to_string(&source).expect("test source");
        assert!(
            body.contains(&format!("fn {function}(")),
            "{reference}: no such test in {}",
            source.display()
        );
        named += 1;
    }
    assert!(named >= 10, "the support table names {named} tests");
}
