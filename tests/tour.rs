//! The code links of docs/tour.md and docs/theory.md still point at real definitions.
//!
//! A link of the form ``[`name`](../path)`` names a definition in a file: `fn name`
//! (Rust), `struct`/`enum`/`trait`/`type`/`const name`, or a GLSL function or struct
//! (`type name(` or `struct name` at the start of a line). ``[`Type::name`](../path)``
//! asks for `fn name` after an `impl … Type` line of that file. A link text that looks
//! like a path (it contains `/` or `.`) only asks for the file to exist. Renaming or
//! moving a function without updating the docs fails here, so the docs cannot go stale
//! silently.
use std::path::{Path, PathBuf};

/// A code link: the name in backticks and the target path relative to the docs file.
#[derive(Debug)]
struct Link {
    name: String,
    target: String,
}

/// Every ``[`…`](…)`` link in `text` whose target is not a URL or another markdown file.
fn code_links(text: &str) -> Vec<Link> {
    let mut links = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find("[`") {
        rest = &rest[start + 2..];
        let Some(end) = rest.find("`](") else { break };
        let name = rest[..end].to_string();
        let after = &rest[end + 3..];
        let Some(close) = after.find(')') else { break };
        let target = after[..close].to_string();
        rest = &after[close..];
        if target.starts_with("http") || target.split('#').next().unwrap().ends_with(".md") {
            continue;
        }
        links.push(Link { name, target });
    }
    links
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// `word` occurs in `line` as a whole identifier.
fn has_word(line: &str, word: &str) -> bool {
    line.match_indices(word).any(|(i, _)| {
        let before = line[..i].chars().next_back();
        let after = line[i + word.len()..].chars().next();
        !before.is_some_and(is_ident_char) && !after.is_some_and(is_ident_char)
    })
}

/// The line defines `name`: a Rust item or a GLSL function or struct.
fn defines(line: &str, name: &str) -> bool {
    let t = line.trim_start();
    // Rust items, with any visibility and qualifiers before the keyword.
    for kw in [
        "fn", "struct", "enum", "trait", "type", "const", "static", "mod",
    ] {
        for (i, _) in t.match_indices(&format!("{kw} {name}")) {
            let before = t[..i].chars().next_back();
            let after = t[i + kw.len() + 1 + name.len()..].chars().next();
            if !before.is_some_and(is_ident_char) && !after.is_some_and(is_ident_char) {
                return true;
            }
        }
    }
    // GLSL: `ReturnType name(` at the start of a line, not a call statement (`x = f(`)
    // nor a declaration alone (`;` right after the parameter list).
    let mut words = t.splitn(2, char::is_whitespace);
    if let (Some(ty), Some(rest)) = (words.next(), words.next()) {
        let ty_ok = ty.chars().all(is_ident_char)
            && !["return", "else", "if", "for", "while", "case"].contains(&ty);
        if ty_ok && rest.trim_start().starts_with(&format!("{name}(")) {
            return !t.trim_end().ends_with(';');
        }
    }
    false
}

/// Why `link` (from a file in `docs_dir`) does not hold, or `None` when it does.
fn check(docs_dir: &Path, link: &Link) -> Option<String> {
    let path: PathBuf = docs_dir.join(link.target.split('#').next().unwrap());
    let Ok(source) = std::fs::read_to_string(&path) else {
        return Some(format!("{} does not exist", link.target));
    };
    let name = link.name.trim_end_matches("()");
    if name.contains('/') || name.contains('.') {
        return None; // a file link: existing is enough
    }
    let lines: Vec<&str> = source.lines().collect();
    let ok = match name.rsplit_once("::") {
        Some((ty, method)) => {
            let ty = ty.rsplit("::").next().unwrap();
            // `fn method` somewhere after an `impl` line that names the type.
            lines
                .iter()
                .position(|l| l.trim_start().starts_with("impl") && has_word(l, ty))
                .is_some_and(|first| lines[first..].iter().any(|l| defines(l, method)))
        }
        None => lines.iter().any(|l| defines(l, name)),
    };
    (!ok).then(|| format!("{} defines no `{}`", link.target, link.name))
}

/// Checks every code link of `doc` (relative to the crate root); at least `min` links.
fn check_doc(doc: &str, min: usize) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join(doc);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let links = code_links(&text);
    assert!(
        links.len() >= min,
        "{doc}: only {} code links (expected at least {min})",
        links.len()
    );
    let dir = path.parent().unwrap();
    let broken: Vec<String> = links.iter().filter_map(|l| check(dir, l)).collect();
    assert!(
        broken.is_empty(),
        "{doc}: {} broken link(s):\n  {}",
        broken.len(),
        broken.join("\n  ")
    );
}

#[test]
fn every_tour_link_names_a_definition() {
    check_doc("docs/tour.md", 40);
}

#[test]
fn every_theory_link_names_a_definition() {
    check_doc("docs/theory.md", 20);
}

#[test]
fn driver_workarounds_links_name_definitions() {
    check_doc("docs/driver-workarounds.md", 5);
}

/// The checker itself: it must accept real definitions and reject what is not one.
#[test]
fn the_checker_tells_definitions_from_mentions() {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let link = |name: &str, target: &str| Link {
        name: name.into(),
        target: target.into(),
    };
    // Real definitions: a Rust method in an impl, a free fn, a struct, GLSL functions.
    for good in [
        link("FlatScene::from_scene", "../src/scene/flatten.rs"),
        link("srgb_encode", "../src/color.rs"),
        link("PushConstants", "../src/gpu_types.rs"),
        link("trace_ray", "../shaders/lib/bvh.glsl"),
        link("fresnel_schlick", "../shaders/lib/brdf.glsl"),
        link("trace.comp", "../shaders/trace.comp"),
    ] {
        assert_eq!(check(&docs, &good), None, "{good:?}");
    }
    // A name the file only calls, a method on the wrong type, a missing file, a typo.
    for bad in [
        link("trace_ray", "../shaders/lib/shade.glsl"),
        link("Camera::from_scene", "../src/scene/flatten.rs"),
        link("from_scene", "../src/scene/no_such_file.rs"),
        link("srgb_encodee", "../src/color.rs"),
    ] {
        assert!(check(&docs, &bad).is_some(), "accepted {bad:?}");
    }
    // Parsing: URLs and markdown links are not code links.
    let links = code_links(
        "see [`a`](../src/a.rs), [`b`](https://x.org) and [`c`](other.md#x); [`d`](../d.glsl)",
    );
    let names: Vec<&str> = links.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["a", "d"]);
}
