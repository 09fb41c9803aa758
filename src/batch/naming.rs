//! Output names for many views: a pattern such as `out/rgb_####.png` or
//! `{scene}/{view}.exr` becomes one path per view.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

/// What a pattern's placeholders stand for, for one view.
pub struct Names<'a> {
    /// The scene file's stem (`Box` for `models/Box.gltf`), or a built-in's name.
    pub scene: &'a str,
    /// What a run of `#` stands for: the view index, the frame number, or (with many
    /// views of many frames) the running index over both.
    pub number: usize,
    /// The view's index in the whole view list (before sharding or skipping).
    pub view: usize,
    /// The animation frame (0 for a scene without animation).
    pub frame: usize,
}

/// Whether `pattern` names each view apart: it holds a `#` run or `{view}`. (`{frame}`
/// alone does not, while every view is frame 0.)
pub fn has_view_placeholder(pattern: &Path) -> bool {
    let s = pattern.to_string_lossy();
    s.contains('#') || s.contains("{view}")
}

/// `pattern` with its placeholders replaced: each run of `#` by [`Names::number`]
/// padded with zeros to the run's length (Blender's convention: `####` → `0007`),
/// `{view}` by the view index, `{frame}` by the frame and `{scene}` by the scene's name.
pub fn expand(pattern: &Path, n: &Names) -> Result<PathBuf> {
    let s = pattern.to_string_lossy();
    let mut out = String::with_capacity(s.len() + 8);
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '#' => {
                let mut width = 1;
                while chars.peek() == Some(&'#') {
                    chars.next();
                    width += 1;
                }
                out.push_str(&format!("{:0width$}", n.number));
            }
            '{' => {
                let mut name = String::new();
                let mut closed = false;
                for d in chars.by_ref() {
                    if d == '}' {
                        closed = true;
                        break;
                    }
                    name.push(d);
                }
                match (closed, name.as_str()) {
                    (true, "view") => out.push_str(&n.view.to_string()),
                    (true, "frame") => out.push_str(&n.frame.to_string()),
                    (true, "scene") => out.push_str(n.scene),
                    _ => bail!(
                        "{}: unknown placeholder {{{name}{}: the output name may hold {{scene}}, \
                         {{view}}, {{frame}} and runs of # (the zero-padded view index)",
                        pattern.display(),
                        if closed { "}" } else { "" }
                    ),
                }
            }
            c => out.push(c),
        }
    }
    Ok(PathBuf::from(out))
}

/// The output of every view, checked to be distinct: two views writing one file would
/// leave only the last.
pub fn outputs(pattern: &Path, names: &[Names]) -> Result<Vec<PathBuf>> {
    let mut seen: HashMap<PathBuf, (usize, usize)> = HashMap::new();
    let mut out = Vec::with_capacity(names.len());
    for n in names {
        let p = expand(pattern, n)?;
        if let Some(other) = seen.insert(p.clone(), (n.view, n.frame)) {
            bail!(
                "view {} of frame {} and view {} of frame {} would both be written to {}: put \
                 # or {{view}} (and {{frame}}) in the output name (-o), e.g. rgb_####.png",
                other.0,
                other.1,
                n.view,
                n.frame,
                p.display()
            );
        }
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(view: usize) -> Names<'static> {
        Names {
            scene: "Box",
            number: view,
            view,
            frame: 0,
        }
    }

    #[test]
    fn hash_runs_pad_and_braces_name() {
        let p = expand(Path::new("out/{scene}/rgb_####.png"), &names(7)).unwrap();
        assert_eq!(p, Path::new("out/Box/rgb_0007.png"));
        let p = expand(Path::new("v{view}_f{frame}_#.exr"), &names(12)).unwrap();
        assert_eq!(p, Path::new("v12_f0_12.exr"));
        // A run shorter than the number is not cut.
        let p = expand(Path::new("##.png"), &names(1234)).unwrap();
        assert_eq!(p, Path::new("1234.png"));
    }

    #[test]
    fn unknown_placeholders_and_collisions_are_errors() {
        let e = expand(Path::new("{camera}.png"), &names(0)).unwrap_err();
        assert!(
            e.to_string().contains("unknown placeholder {camera}"),
            "{e}"
        );
        let e = expand(Path::new("{view.png"), &names(0)).unwrap_err();
        assert!(
            e.to_string().contains("unknown placeholder {view.png"),
            "{e}"
        );
        let e = outputs(Path::new("{scene}.png"), &[names(0), names(1)]).unwrap_err();
        assert!(
            e.to_string().contains("view 0 of frame 0 and view 1"),
            "{e}"
        );
        assert!(has_view_placeholder(Path::new("a_##.png")));
        assert!(!has_view_placeholder(Path::new("a_{frame}.png")));
    }
}
