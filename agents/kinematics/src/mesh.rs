//! Collision meshes of a URDF: where a `<mesh filename>` points, and the vertices of an STL or
//! OBJ file.
//!
//! A mesh becomes its convex hull ([`crate::Shape::Hull`]): the hull holds the mesh, so a
//! distance measured to it is never larger than the distance to the mesh (conservative).
//!
//! Paths resolve as ROS resolves them ([`resolve`]): relative to the URDF's folder, `file://`
//! absolute, and `package://NAME/rest` under the first of
//! 1. each root of `ROS_PACKAGE_PATH` that holds a folder `NAME` (or is itself named `NAME`),
//! 2. each prefix of `AMENT_PREFIX_PATH` whose `share/NAME` exists,
//! 3. the folders above the URDF, the nearest one named `NAME`.

use std::path::{Path, PathBuf};

use crate::{KinematicsError, Result};

/// Largest number of vertices a mesh may bring (a collision mesh is coarse; this bounds memory
/// and the hull's cost on a bad file).
pub const MAX_MESH_VERTICES: usize = 2_000_000;

/// Where the mesh `filename` of `link` in the URDF at `urdf` is, or an error naming the link,
/// the filename and where it was looked for.
pub fn resolve(link: &str, filename: &str, urdf: &Path) -> Result<PathBuf> {
    let dir = urdf.parent().unwrap_or(Path::new("."));
    let not_found = |looked: Vec<PathBuf>| KinematicsError::Mesh {
        link: link.to_owned(),
        file: filename.to_owned(),
        detail: format!(
            "not found; looked in {}",
            looked
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    if let Some(rest) = filename.strip_prefix("package://") {
        let (name, rest) = rest.split_once('/').ok_or_else(|| KinematicsError::Mesh {
            link: link.to_owned(),
            file: filename.to_owned(),
            detail: "expected package://NAME/path".into(),
        })?;
        let mut looked = Vec::new();
        let roots = std::env::var_os("ROS_PACKAGE_PATH")
            .map(|v| std::env::split_paths(&v).collect::<Vec<_>>())
            .unwrap_or_default();
        for root in roots.iter().filter(|r| !r.as_os_str().is_empty()) {
            let inside = root.join(name);
            looked.push(inside.clone());
            if inside.is_dir() {
                return Ok(inside.join(rest));
            }
            if root.file_name().is_some_and(|n| n == name) && root.is_dir() {
                return Ok(root.join(rest));
            }
        }
        let prefixes = std::env::var_os("AMENT_PREFIX_PATH")
            .map(|v| std::env::split_paths(&v).collect::<Vec<_>>())
            .unwrap_or_default();
        for prefix in prefixes.iter().filter(|r| !r.as_os_str().is_empty()) {
            let share = prefix.join("share").join(name);
            looked.push(share.clone());
            if share.is_dir() {
                return Ok(share.join(rest));
            }
        }
        for up in dir.ancestors() {
            if up.file_name().is_some_and(|n| n == name) {
                return Ok(up.join(rest));
            }
        }
        looked.push(dir.to_path_buf());
        return Err(not_found(looked));
    }
    if let Some(abs) = filename.strip_prefix("file://") {
        return Ok(PathBuf::from(abs));
    }
    if filename.contains("://") {
        return Err(KinematicsError::Mesh {
            link: link.to_owned(),
            file: filename.to_owned(),
            detail: "only package://, file:// and plain paths are read".into(),
        });
    }
    let p = Path::new(filename);
    Ok(if p.is_absolute() {
        p.to_path_buf()
    } else {
        dir.join(p)
    })
}

/// The mesh `filename` of `link` as a [`crate::Shape::Hull`] of its vertices times `scale`
/// (finite, non-zero per axis), found from `anchor` (the URDF, or the cell file, that names it;
/// [`resolve`]) and read through `read`; with the path it was read from.
pub fn load(
    link: &str,
    filename: &str,
    anchor: &Path,
    scale: Option<[f64; 3]>,
    read: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>,
) -> Result<(crate::Shape, PathBuf)> {
    let err = |detail: String| KinematicsError::Mesh {
        link: link.to_owned(),
        file: filename.to_owned(),
        detail,
    };
    let k = scale.unwrap_or([1.0; 3]);
    if k.iter().any(|x| !x.is_finite() || *x == 0.0) {
        return Err(err(format!("scale {k:?} must be finite and not 0")));
    }
    let path = resolve(link, filename, anchor)?;
    let bytes = read(&path).map_err(|e| err(format!("cannot read {}: {e}", path.display())))?;
    let points: Vec<[f64; 3]> = vertices(link, filename, &path, &bytes)?
        .into_iter()
        .map(|p| [p[0] * k[0], p[1] * k[1], p[2] * k[2]])
        .collect();
    Ok((
        crate::Shape::Hull {
            points: points.into(),
        },
        path,
    ))
}

/// The vertices of the mesh file `path` (`file` as the URDF names it, for errors), by its
/// extension: STL (binary or ASCII) or OBJ (Wavefront: its `v` lines).
pub fn vertices(link: &str, file: &str, path: &Path, bytes: &[u8]) -> Result<Vec<[f64; 3]>> {
    let err = |detail: String| KinematicsError::Mesh {
        link: link.to_owned(),
        file: file.to_owned(),
        detail,
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let v = match ext.as_str() {
        "stl" => stl(bytes).map_err(err)?,
        "obj" => obj(bytes).map_err(err)?,
        other => {
            return Err(err(format!(
                "{} meshes are not read (STL or OBJ: export the collision mesh as one of them)",
                if other.is_empty() {
                    "extension-less"
                } else {
                    other
                }
            )));
        }
    };
    if v.is_empty() {
        return Err(err("the mesh has no vertices".into()));
    }
    if let Some(bad) = v.iter().find(|p| p.iter().any(|x| !x.is_finite())) {
        return Err(err(format!("vertex {bad:?} is not finite")));
    }
    Ok(v)
}

/// An STL file's vertices: binary when its size is that of the triangle count in its header,
/// ASCII otherwise.
fn stl(bytes: &[u8]) -> std::result::Result<Vec<[f64; 3]>, String> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            if n * 3 > MAX_MESH_VERTICES {
                return Err(format!("{n} triangles is more than a collision mesh needs"));
            }
            let f = |at: usize| {
                f64::from(f32::from_le_bytes([
                    bytes[at],
                    bytes[at + 1],
                    bytes[at + 2],
                    bytes[at + 3],
                ]))
            };
            let mut out = Vec::with_capacity(n * 3);
            for t in 0..n {
                // Normal (12 bytes), three vertices (36), attribute count (2).
                let base = 84 + t * 50 + 12;
                for k in 0..3 {
                    let at = base + k * 12;
                    out.push([f(at), f(at + 4), f(at + 8)]);
                }
            }
            return Ok(out);
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        "neither a binary STL (its size does not match its triangle count) nor ASCII".to_string()
    })?;
    if !text.trim_start().starts_with("solid") {
        return Err("not an STL file (no `solid` and the size does not match a binary one)".into());
    }
    numbered_lines(text, "vertex")
}

/// An OBJ file's `v` lines.
fn obj(bytes: &[u8]) -> std::result::Result<Vec<[f64; 3]>, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "an OBJ file must be text".to_string())?;
    numbered_lines(text, "v")
}

/// The three numbers after `word` on every line that starts with it.
fn numbered_lines(text: &str, word: &str) -> std::result::Result<Vec<[f64; 3]>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        if it.next() != Some(word) {
            continue;
        }
        let mut p = [0.0; 3];
        for x in &mut p {
            *x = it
                .next()
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| format!("line {}: `{}` needs three numbers", i + 1, line.trim()))?;
        }
        out.push(p);
        if out.len() > MAX_MESH_VERTICES {
            return Err(format!(
                "more than {MAX_MESH_VERTICES} vertices is more than a collision mesh needs"
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary_stl(triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend((triangles.len() as u32).to_le_bytes());
        for t in triangles {
            b.extend([0u8; 12]);
            for v in t {
                for x in v {
                    b.extend(x.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    }

    #[test]
    fn binary_and_ascii_stl_and_obj_give_their_vertices() {
        let tri = [[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5]]];
        let v = vertices("l", "a.stl", Path::new("a.stl"), &binary_stl(&tri)).unwrap();
        assert_eq!(v, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5]]);
        let ascii = "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 2 0.5\n  endloop\n endfacet\nendsolid x\n";
        let v = vertices("l", "a.STL", Path::new("a.STL"), ascii.as_bytes()).unwrap();
        assert_eq!(v, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5]]);
        let obj = "# cube corner\nv 0 0 0\nv 1 0 0\nvn 0 0 1\nv 0 2 0.5\nf 1 2 3\n";
        let v = vertices("l", "a.obj", Path::new("a.obj"), obj.as_bytes()).unwrap();
        assert_eq!(v.len(), 3);
    }

    #[test]
    fn bad_mesh_files_are_refused_naming_the_link_and_the_file() {
        let e = vertices("wrist", "w.dae", Path::new("w.dae"), b"<COLLADA/>").unwrap_err();
        assert!(
            e.to_string().contains("wrist") && e.to_string().contains("w.dae"),
            "{e}"
        );
        let e = vertices("wrist", "w.stl", Path::new("w.stl"), b"garbage").unwrap_err();
        assert!(e.to_string().contains("not an STL"), "{e}");
        let e = vertices("wrist", "w.obj", Path::new("w.obj"), b"v 1 2\n").unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
        let e = vertices("wrist", "w.obj", Path::new("w.obj"), b"# empty\n").unwrap_err();
        assert!(e.to_string().contains("no vertices"), "{e}");
    }

    #[test]
    fn package_paths_resolve_through_the_folders_above_the_urdf() {
        let urdf = Path::new("/robots/example-robot-data/robots/ur_description/urdf/ur5.urdf");
        // Without ROS_PACKAGE_PATH naming it, the nearest folder above named like the package.
        let p = resolve(
            "l",
            "package://example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl",
            urdf,
        )
        .unwrap();
        assert_eq!(
            p,
            Path::new(
                "/robots/example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"
            )
        );
        assert_eq!(
            resolve("l", "meshes/a.stl", urdf).unwrap(),
            Path::new("/robots/example-robot-data/robots/ur_description/urdf/meshes/a.stl")
        );
        assert_eq!(
            resolve("l", "file:///m/a.stl", urdf).unwrap(),
            Path::new("/m/a.stl")
        );
        let e = resolve("base", "package://nowhere/a.stl", urdf).unwrap_err();
        assert!(
            e.to_string().contains("base") && e.to_string().contains("nowhere"),
            "{e}"
        );
        assert!(resolve("l", "http://x/a.stl", urdf).is_err());
    }
}
