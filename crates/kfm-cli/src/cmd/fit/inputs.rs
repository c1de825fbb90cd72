//! The landmark inputs of `kfm fit`: files, directories of them, and
//! standard input (one file's contents, or JSON documents one after another).

use crate::error::{CliError, CliResult};
use anyhow::{Context, anyhow};
use std::collections::HashMap;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// What `--landmarks` names.
pub enum Inputs {
    /// Files, directories expanded (sorted, so batches are reproducible).
    Files(Vec<PathBuf>),
    /// `-`: standard input.
    Stdin,
}

impl Inputs {
    /// Expands `--landmarks`: directories to the landmark files they hold,
    /// `-` (alone) to standard input.
    pub fn collect(paths: &[PathBuf]) -> CliResult<Self> {
        if paths.iter().any(|p| p.as_os_str() == "-") {
            if paths.len() > 1 {
                return Err(CliError::input(anyhow!(
                    "--landmarks -: standard input is read alone, not with other files"
                )));
            }
            return Ok(Self::Stdin);
        }
        let mut files = Vec::new();
        for path in paths {
            if path.is_dir() {
                let entries = std::fs::read_dir(path)
                    .with_context(|| format!("{}: cannot list the directory", path.display()))
                    .map_err(CliError::input)?;
                let mut found: Vec<PathBuf> = entries
                    .filter_map(Result::ok)
                    .map(|e| e.path())
                    .filter(|p| p.is_file() && is_landmark_file(p))
                    .collect();
                found.sort();
                if found.is_empty() {
                    return Err(CliError::input(anyhow!(
                        "{}: the directory holds no landmark files (.json, .pts, .csv, .txt)",
                        path.display()
                    )));
                }
                files.extend(found);
            } else {
                files.push(path.clone());
            }
        }
        Ok(Self::Files(files))
    }

    /// The folders the inputs are in (directories given, parents of files).
    pub fn folders(paths: &[PathBuf]) -> Vec<PathBuf> {
        paths
            .iter()
            .filter(|p| p.as_os_str() != "-")
            .map(|p| {
                if p.is_dir() {
                    p.clone()
                } else {
                    match p.parent() {
                        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                        _ => PathBuf::from("."),
                    }
                }
            })
            .collect()
    }
}

/// The extensions a directory is searched for.
fn is_landmark_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("json" | "pts" | "csv" | "txt")
    )
}

/// One document to read: a landmark file, or a document of standard input.
pub struct Doc {
    /// What the report's `input` says: the file, or `-`.
    pub input: PathBuf,
    /// What errors name: the file, `<stdin>`, or `<stdin>:LINE` for a
    /// document of a stream.
    pub origin: PathBuf,
    /// The file's stem: what `--images` photos are found by.
    pub stem: String,
    /// What outputs are named after: the stem, or the whole file name when
    /// another file of the batch has the same stem ([`output_names`]).
    pub name: String,
    /// 0-based position in a stream of JSON documents on standard input.
    pub document: Option<usize>,
    /// The bytes, for standard input (files are read when parsed).
    pub bytes: Option<Vec<u8>>,
}

/// The name each file's outputs are named after: its stem, unless another
/// file of the batch has the same stem (`astronaut.json` and
/// `astronaut.pts`), in which case the whole file name (`astronaut.json`,
/// giving `astronaut.json.glb`). Files whose whole names are equal too
/// (`a/x.json`, `b/x.json`) keep their stem and collide, and the batch
/// refuses to let one overwrite the other.
pub fn output_names(files: &[PathBuf]) -> Vec<Option<String>> {
    let stem = |p: &PathBuf| p.file_stem().and_then(|s| s.to_str()).map(str::to_owned);
    let whole = |p: &PathBuf| p.file_name().and_then(|s| s.to_str()).map(str::to_owned);
    let mut stems: HashMap<String, usize> = HashMap::new();
    let mut names: HashMap<String, usize> = HashMap::new();
    for p in files {
        *stems.entry(stem(p).unwrap_or_default()).or_default() += 1;
        *names.entry(whole(p).unwrap_or_default()).or_default() += 1;
    }
    files
        .iter()
        .map(|p| {
            let (s, n) = (stem(p)?, whole(p)?);
            let shared = stems.get(&s).copied().unwrap_or(0) > 1;
            // Only where the whole name tells the files apart.
            let unique = names.get(&n).copied().unwrap_or(0) == 1;
            Some(if shared && unique { n } else { s })
        })
        .collect()
}

impl Doc {
    /// A landmark file whose outputs are named after `name` (its stem when `None`).
    pub fn file(path: &Path, name: Option<&str>) -> CliResult<Self> {
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .map(str::to_owned)
            .ok_or_else(|| {
                CliError::input(anyhow!(
                    "{}: not a file name kfm can name outputs after",
                    path.display()
                ))
            })?;
        Ok(Self {
            input: path.to_path_buf(),
            origin: path.to_path_buf(),
            name: name.map_or_else(|| stem.clone(), str::to_owned),
            stem,
            document: None,
            bytes: None,
        })
    }
}

/// The documents of standard input, read as they arrive: when it starts
/// with `[` or `{`, JSON documents one after another (one per line, or
/// pretty-printed over several), each at most [`kfm::dlm::MAX_INPUT_BYTES`];
/// otherwise the whole input is one document (CSV, text, `.pts`).
pub struct StdinDocs {
    reader: std::io::BufReader<std::io::Stdin>,
    /// The current line and how far it has been scanned.
    line: Vec<u8>,
    at: usize,
    /// 1-based number of the current line.
    line_number: usize,
    next: usize,
    /// `None` until the first byte is seen; then whether the input is a JSON stream.
    json: Option<bool>,
    done: bool,
}

impl StdinDocs {
    /// Standard input, not yet read.
    pub fn new() -> Self {
        Self {
            reader: std::io::BufReader::new(std::io::stdin()),
            line: Vec::new(),
            at: 0,
            line_number: 0,
            next: 0,
            json: None,
            done: false,
        }
    }

    /// Makes the current line available; `false` at the end of the input.
    fn fill(&mut self) -> CliResult<bool> {
        if self.at < self.line.len() {
            return Ok(true);
        }
        self.line.clear();
        self.at = 0;
        let n = (&mut self.reader)
            .take(kfm::dlm::MAX_INPUT_BYTES + 1)
            .read_until(b'\n', &mut self.line)
            .map_err(|e| CliError::failure(anyhow!("<stdin>: cannot read: {e}")))?;
        self.line_number += 1;
        Ok(n > 0)
    }

    fn too_large(&self, origin: &Path) -> CliError {
        CliError::input(anyhow!(
            "{}: more than the {}-byte limit for a landmark file",
            origin.display(),
            kfm::dlm::MAX_INPUT_BYTES
        ))
    }

    /// The whole rest of the input as one document.
    fn whole(&mut self) -> CliResult<Option<Doc>> {
        let mut bytes = self.line[self.at..].to_vec();
        self.at = self.line.len();
        (&mut self.reader)
            .take(kfm::dlm::MAX_INPUT_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| CliError::failure(anyhow!("<stdin>: cannot read: {e}")))?;
        let origin = PathBuf::from("<stdin>");
        if bytes.len() as u64 > kfm::dlm::MAX_INPUT_BYTES {
            return Err(self.too_large(&origin));
        }
        self.done = true;
        Ok(Some(Doc {
            input: PathBuf::from("-"),
            origin,
            stem: "stdin".to_owned(),
            name: "stdin".to_owned(),
            document: None,
            bytes: Some(bytes),
        }))
    }

    /// The next JSON document: bytes up to the bracket that closes the first one.
    fn json_document(&mut self) -> CliResult<Option<Doc>> {
        let mut doc = Vec::new();
        let (mut depth, mut in_string, mut escaped) = (0usize, false, false);
        let mut first_line = None;
        loop {
            if !self.fill()? {
                self.done = true;
                break;
            }
            let byte = self.line[self.at];
            self.at += 1;
            if first_line.is_none() {
                if byte.is_ascii_whitespace() {
                    continue;
                }
                first_line = Some(self.line_number);
            }
            doc.push(byte);
            if doc.len() as u64 > kfm::dlm::MAX_INPUT_BYTES {
                self.done = true;
                return Err(self.too_large(&self.origin(first_line)));
            }
            if in_string {
                match (escaped, byte) {
                    (true, _) => escaped = false,
                    (false, b'\\') => escaped = true,
                    (false, b'"') => in_string = false,
                    _ => {}
                }
                continue;
            }
            match byte {
                b'"' => in_string = true,
                b'[' | b'{' => depth += 1,
                b']' | b'}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        break;
                    }
                }
                // Anything outside a document runs to the end of its line,
                // for the parser to name.
                b'\n' if depth == 0 => break,
                _ => {}
            }
        }
        if doc.iter().all(u8::is_ascii_whitespace) {
            return Ok(None);
        }
        let document = self.next;
        self.next += 1;
        Ok(Some(Doc {
            input: PathBuf::from("-"),
            origin: self.origin(first_line),
            stem: format!("stdin_{document}"),
            name: format!("stdin_{document}"),
            document: Some(document),
            bytes: Some(doc),
        }))
    }

    fn origin(&self, line: Option<usize>) -> PathBuf {
        PathBuf::from(format!("<stdin>:{}", line.unwrap_or(self.line_number)))
    }

    /// The next document, `None` at the end.
    pub fn next_doc(&mut self) -> CliResult<Option<Doc>> {
        if self.done {
            return Ok(None);
        }
        if self.json.is_none() {
            // Skip leading white space to see what the input is.
            loop {
                if !self.fill()? {
                    self.done = true;
                    // Empty: one empty document, for the parser to refuse.
                    return Ok(Some(Doc {
                        input: PathBuf::from("-"),
                        origin: PathBuf::from("<stdin>"),
                        stem: "stdin".to_owned(),
                        name: "stdin".to_owned(),
                        document: None,
                        bytes: Some(Vec::new()),
                    }));
                }
                match self.line[self.at..]
                    .iter()
                    .position(|b| !b.is_ascii_whitespace())
                {
                    Some(i) => {
                        self.at += i;
                        let first = self.line[self.at];
                        self.json = Some(first == b'[' || first == b'{');
                        break;
                    }
                    None => self.at = self.line.len(),
                }
            }
        }
        if self.json == Some(true) {
            self.json_document()
        } else {
            self.whole()
        }
    }
}
