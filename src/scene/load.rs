//! Reading a scene file: TOML parse errors and validation problems, each with file, line, field
//! and a fix.

use super::{validate, Scene};
use std::fmt;
use std::path::{Path, PathBuf};

/// One invalid field of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Field path, e.g. `fluid[0].min`.
    pub field: String,
    /// 1-based line of the field in the file (0 when the field is absent from the file).
    pub line: usize,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub fix: String,
}

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{}: cannot read the scene file: {source}", path.display())]
    Io {
        /// Scene file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not valid TOML or does not match the scene format.
    #[error("{}:{line}:{column}: {message}\n  fix: {fix}", path.display())]
    Parse {
        /// Scene file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message (names the field).
        message: String,
        /// How to fix it.
        fix: String,
    },
    /// Fields have impossible values.
    #[error("{}", Invalid(path, problems))]
    Invalid {
        /// Scene file.
        path: PathBuf,
        /// Every invalid field.
        problems: Vec<Problem>,
    },
}

struct Invalid<'a>(&'a Path, &'a [Problem]);

impl fmt::Display for Invalid<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.1.len();
        write!(
            f,
            "{}: {n} invalid field{}",
            self.0.display(),
            if n == 1 { "" } else { "s" }
        )?;
        for p in self.1 {
            if p.line > 0 {
                write!(
                    f,
                    "\n  {}:{}: field `{}`: {}",
                    self.0.display(),
                    p.line,
                    p.field,
                    p.message
                )?;
            } else {
                write!(
                    f,
                    "\n  {}: field `{}`: {}",
                    self.0.display(),
                    p.field,
                    p.message
                )?;
            }
            write!(f, "\n    fix: {}", p.fix)?;
        }
        Ok(())
    }
}

/// Reads and validates the scene file at `path`.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut scene = parse(&text, path)?;
    scene.base_dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    if scene.name.is_empty() {
        scene.name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    Ok(scene)
}

/// Validates a scene changed after loading (e.g. by a resolution override); `path` is used in
/// messages only. Problems carry no line numbers.
pub fn revalidate(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    let problems: Vec<Problem> = validate::check(scene)
        .into_iter()
        .map(|(field, message, fix)| Problem {
            field,
            line: 0,
            message,
            fix,
        })
        .collect();
    if problems.is_empty() {
        Ok(())
    } else {
        Err(SceneError::Invalid {
            path: path.to_path_buf(),
            problems,
        })
    }
}

/// Parses and validates scene `text`; `path` is used in messages only.
pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
    let scene: Scene = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
        let message = e.message().to_string();
        SceneError::Parse {
            path: path.to_path_buf(),
            line,
            column,
            fix: fix_for(&message),
            message,
        }
    })?;
    let problems = validate::check(&scene);
    if problems.is_empty() {
        return Ok(scene);
    }
    let doc = toml_edit::Document::parse(text.to_string()).ok();
    let problems = problems
        .into_iter()
        .map(|(field, message, fix)| {
            let line = doc
                .as_ref()
                .and_then(|d| locate(d, &field))
                .map(|offset| line_col(text, offset).0)
                .unwrap_or(0);
            Problem {
                field,
                line,
                message,
                fix,
            }
        })
        .collect();
    Err(SceneError::Invalid {
        path: path.to_path_buf(),
        problems,
    })
}

/// A fix suggestion for a parser message.
fn fix_for(message: &str) -> String {
    if message.contains("unknown field `vorticity_change`")
        || message.contains("unknown field `energy_budget`")
    {
        "delete the line: since 2026-12-16 the Rankine refinement always feeds back the dissipated vorticity magnitude and its core radius bounds its feedback gain, so it needs neither option (docs/study.md)"
            .into()
    } else if message.contains("unknown field") {
        "remove or rename the field; the accepted names are listed above and in scenes/README.md"
            .into()
    } else if message.contains("missing field") {
        "add the field; scenes/README.md lists every field with its unit and default".into()
    } else if message.contains("unknown variant") {
        "use one of the listed values".into()
    } else if message.contains("invalid length") {
        "vectors have three components [x, y, z]".into()
    } else if message.contains("invalid type") {
        "give the value the type shown (numbers need a decimal point or digits, strings need quotes)"
            .into()
    } else {
        "see scenes/README.md for the scene format".into()
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
    (line, column)
}

/// Byte offset of field path `field` (e.g. `fluid[1].min`, `solver.cfl_factor`) in the document.
fn locate(doc: &toml_edit::Document<String>, field: &str) -> Option<usize> {
    let mut item: &toml_edit::Item = doc.as_item();
    let mut last_span = None;
    for part in field.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let next = item.get(key)?;
        item = next;
        if let Some(s) = item.span() {
            last_span = Some(s.start);
        }
        if let Some(i) = index {
            item = match item {
                toml_edit::Item::ArrayOfTables(a) => {
                    let t = a.get(i)?;
                    if let Some(s) = t.span() {
                        last_span = Some(s.start);
                    }
                    // Re-enter as an item through the table's own keys below.
                    return locate_in_table(t, field.split_once("].").map(|x| x.1), last_span);
                }
                other => other.get(i)?,
            };
            if let Some(s) = item.span() {
                last_span = Some(s.start);
            }
        }
    }
    last_span
}

fn locate_in_table(
    t: &toml_edit::Table,
    rest: Option<&str>,
    fallback: Option<usize>,
) -> Option<usize> {
    let Some(rest) = rest else { return fallback };
    let key = rest.split(['.', '[']).next()?;
    match t.get(key) {
        Some(item) => item.span().map(|s| s.start).or(fallback),
        None => fallback,
    }
}
