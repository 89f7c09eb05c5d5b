//! The files a run was made from — the cell file and every file it names (URDFs, recorded
//! paths) — kept with the run: as attachments of `run.mcap` (what `armada report DIR` loads the
//! cell from) and as a copy under `DIR/cell/` with the same relative layout, so that the copied
//! cell file loads as it is (`armada plan DIR/cell/…/<cell>.toml`).

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use anyhow::Context as _;
use armada_motion::Cell;

/// The MCAP media type of the cell file's attachment (the one attachment of that type).
pub const CELL_MEDIA_TYPE: &str = "application/toml";

/// The directory of the copy, inside the run's directory.
pub const COPY_DIR: &str = "cell";

/// One input file: the path the cell's loading used (the attachment's name), and its bytes.
#[derive(Debug, Clone)]
pub struct Input {
    /// The path as the cell resolved it (cell file as given, the others against its directory).
    pub path: PathBuf,
    /// MCAP media type: [`CELL_MEDIA_TYPE`], `application/xml` (URDF), `model/stl` or `model/obj`
    /// (collision meshes) or `text/csv`.
    pub media_type: &'static str,
    /// The file's content.
    pub data: Vec<u8>,
}

/// Reads the cell file and every file it names, the cell file first.
pub fn read(cell: &Cell) -> anyhow::Result<Vec<Input>> {
    std::iter::once(cell.file.clone())
        .chain(cell.files())
        .enumerate()
        .map(|(i, path)| {
            let data = std::fs::read(&path).with_context(|| {
                format!("cannot read {} to keep it with the run", path.display())
            })?;
            let media_type = if i == 0 {
                CELL_MEDIA_TYPE
            } else {
                match path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase)
                    .as_deref()
                {
                    Some("csv") => "text/csv",
                    Some("stl") => "model/stl",
                    Some("obj") => "model/obj",
                    _ => "application/xml",
                }
            };
            Ok(Input {
                path,
                media_type,
                data,
            })
        })
        .collect()
}

/// `path` without `.` and `..` components (lexically, as the cell's loading joined them).
pub(crate) fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

/// Absolute and [`lexical`].
fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    if path.is_absolute() {
        return Ok(lexical(path));
    }
    let cwd = std::env::current_dir().context("cannot find the current directory")?;
    Ok(lexical(&cwd.join(path)))
}

/// Copies `inputs` under `dir/cell/`, keeping their layout relative to the deepest directory
/// that holds them all; returns the copy of the cell file (the first input).
pub fn write_copy(inputs: &[Input], dir: &Path) -> anyhow::Result<PathBuf> {
    let paths = inputs
        .iter()
        .map(|i| absolute(&i.path))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // The deepest common directory of every input.
    let mut common = paths
        .first()
        .and_then(|p| p.parent())
        .map(Path::to_path_buf)
        .unwrap_or_default();
    for p in &paths {
        while !p.starts_with(&common) {
            if !common.pop() {
                break;
            }
        }
    }
    let root = dir.join(COPY_DIR);
    let mut first = None;
    for (input, path) in inputs.iter().zip(&paths) {
        let rel = path.strip_prefix(&common).unwrap_or(path);
        let rel: PathBuf = rel
            .components()
            .filter(|c| matches!(c, Component::Normal(_)))
            .collect();
        let to = root.join(&rel);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        std::fs::write(&to, &input.data)
            .with_context(|| format!("cannot write {}", to.display()))?;
        first.get_or_insert(to);
    }
    first.context("no input files to copy")
}

/// Loads the cell of a recorded run from its attachments (name → bytes, as
/// [`super::mcap::read_attachments`] returns them): `None` when the recording has no cell
/// attachment (recorded before runs kept their inputs).
pub fn load_cell(
    attachments: &BTreeMap<String, (String, Vec<u8>)>,
) -> Option<anyhow::Result<Cell>> {
    let (name, (_, data)) = attachments
        .iter()
        .find(|(_, (media, _))| media == CELL_MEDIA_TYPE)?;
    let text = match String::from_utf8(data.clone()) {
        Ok(t) => t,
        Err(_) => {
            return Some(Err(anyhow::anyhow!(
                "run.mcap: the cell {name} is not UTF-8"
            )));
        }
    };
    let read = |p: &Path| -> std::io::Result<Vec<u8>> {
        let key = p.display().to_string();
        match attachments.get(&key) {
            Some((_, bytes)) => Ok(bytes.clone()),
            None => Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("{key} is not among run.mcap's attachments"),
            )),
        }
    };
    Some(
        Cell::parse_with(&text, Path::new(name), &read)
            .with_context(|| format!("run.mcap: the recorded cell {name}")),
    )
}
