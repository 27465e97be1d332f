//! three.js, vendored in `vendor/` (see its README), as one classic `<script>` body that
//! defines `THREE` (the library) and `THREE_ORBIT` (its `OrbitControls`).
//!
//! The vendored files are ES modules that import one another by URL, and a page opened from
//! disk can neither fetch nor import them. So each module becomes a function: its `import`
//! statements become destructurings of the namespaces already built, its `export` lists the
//! object it returns. The files stay byte for byte what npm ships (their sha256 is checked),
//! and the rewriting is this file's few statements, not a bundler's.

use std::sync::OnceLock;

/// The vendored release.
pub const VERSION: &str = "0.185.0";

/// A vendored file: its name in `vendor/`, its text and the sha256 its README records.
pub struct VendoredFile {
    pub name: &'static str,
    pub text: &'static str,
    pub sha256: &'static str,
}

/// The files, in the order they are defined in the page.
pub const FILES: [VendoredFile; 3] = [
    VendoredFile {
        name: "three.core.min.js",
        text: include_str!("vendor/three.core.min.js"),
        sha256: "0e9dd2793e01d0d9eb4f2ab00b4ffcdd4488275ebebee5c31fa8d347bc29f0bf",
    },
    VendoredFile {
        name: "three.module.min.js",
        text: include_str!("vendor/three.module.min.js"),
        sha256: "86bcee248b64f44bcfc23c331ae74619061957d59cab040171dcb6fb5900beb6",
    },
    VendoredFile {
        name: "OrbitControls.js",
        text: include_str!("vendor/OrbitControls.js"),
        sha256: "faabb4e8dfd9235ee4a9fd7c9a3d75f90f1689dbd4944bd6fd32117dacec5f93",
    },
];

/// The namespace each module is bound to, and the specifiers that import it.
const NAMESPACES: [(&str, &[&str]); 3] = [
    ("THREE_CORE", &["./three.core.min.js"]),
    ("THREE", &["three", "./three.module.min.js"]),
    ("THREE_ORBIT", &["three/addons/controls/OrbitControls.js"]),
];

/// The script that defines `THREE` and `THREE_ORBIT`, built once.
pub fn script() -> &'static str {
    static SCRIPT: OnceLock<String> = OnceLock::new();
    SCRIPT.get_or_init(|| {
        let mut out = format!("// three.js {VERSION} (MIT), from src/output/vendor/\n");
        for (file, (namespace, _)) in FILES.iter().zip(NAMESPACES) {
            let module = as_function(file.text, namespace)
                .unwrap_or_else(|e| panic!("vendor/{}: {e}", file.name));
            out += &module;
        }
        out
    })
}

/// An `import {...} from "..."` or `export {...} [from "..."]` statement.
#[derive(Debug, PartialEq)]
struct Statement {
    export: bool,
    /// `(name in the source module, name here)` pairs.
    names: Vec<(String, String)>,
    from: Option<String>,
    /// Byte range in the module's text.
    span: std::ops::Range<usize>,
}

/// The module `text` as `const NAMESPACE = (function () { ... })();`.
fn as_function(text: &str, namespace: &str) -> Result<String, String> {
    let statements = statements(text)?;
    let mut prologue = String::new();
    let mut exported = Vec::new();
    for s in &statements {
        let source = s.from.as_deref().map(namespace_of).transpose()?;
        match (s.export, source) {
            (false, Some(ns)) => {
                let names: Vec<String> = s.names.iter().map(|(a, b)| format!("{a}: {b}")).collect();
                prologue += &format!("const {{ {} }} = {ns};\n", names.join(", "));
            }
            (true, Some(ns)) => {
                exported.extend(s.names.iter().map(|(a, b)| format!("{b}: {ns}.{a}")))
            }
            (true, None) => exported.extend(s.names.iter().map(|(a, b)| format!("{b}: {a}"))),
            (false, None) => return Err("an import without `from`".into()),
        }
    }
    let mut body = String::with_capacity(text.len());
    let mut at = 0;
    for s in &statements {
        body += &text[at..s.span.start];
        at = s.span.end;
    }
    body += &text[at..];
    Ok(format!(
        "const {namespace} = (function () {{\n\"use strict\";\n{prologue}{body}\nreturn {{ {} }};\n}})();\n",
        exported.join(", ")
    ))
}

fn namespace_of(specifier: &str) -> Result<&'static str, String> {
    NAMESPACES
        .iter()
        .find(|(_, specs)| specs.contains(&specifier))
        .map(|(ns, _)| *ns)
        .ok_or_else(|| format!("imports {specifier:?}, which is not vendored"))
}

/// Every `import {...}` and `export {...}` statement of `text`: those that open a statement
/// (at the start, or after `;`, `}` or a line break), not the words in comments or strings.
fn statements(text: &str) -> Result<Vec<Statement>, String> {
    let mut found = Vec::new();
    for keyword in ["import", "export"] {
        for (start, _) in text.match_indices(keyword) {
            let before = text[..start].trim_end_matches([' ', '\t']);
            let opens = before.is_empty() || before.ends_with([';', '}', '\n', '/']);
            let rest = text[start + keyword.len()..].trim_start();
            if opens && rest.starts_with('{') {
                found.push(parse_statement(text, start, keyword == "export")?);
            }
        }
    }
    found.sort_by_key(|s| s.span.start);
    Ok(found)
}

/// The statement opening at byte `start` of `text`.
fn parse_statement(text: &str, start: usize, export: bool) -> Result<Statement, String> {
    let open = start + text[start..].find('{').unwrap();
    let close = open
        + text[open..]
            .find('}')
            .ok_or("an import or export list is not closed")?;
    let names = text[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(|n| match n.split_once(" as ") {
            Some((a, b)) => (a.trim().to_string(), b.trim().to_string()),
            None => (n.to_string(), n.to_string()),
        })
        .collect();
    let mut end = close + 1;
    let mut from = None;
    let rest = &text[end..];
    let trimmed = rest.trim_start();
    if let Some(after) = trimmed.strip_prefix("from") {
        let after = after.trim_start();
        let quote = after.chars().next().ok_or("nothing after `from`")?;
        let spec_end = after[1..]
            .find(quote)
            .ok_or("the module name is not closed")?;
        from = Some(after[1..1 + spec_end].to_string());
        end = text.len() - after.len() + spec_end + 2;
    }
    if text[end..].trim_start().starts_with(';') {
        end += text[end..].find(';').unwrap() + 1;
    }
    Ok(Statement {
        export,
        names,
        from,
        span: start..end,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imports_and_exports_become_a_function() {
        let text = "/* import{x} in a comment */\nimport{A as a,B}from\"three\";let c=a+B;export{c as C,a};";
        let out = as_function(text, "MINE").unwrap();
        assert!(out.starts_with("const MINE = (function () {"), "{out}");
        assert!(out.contains("const { A: a, B: B } = THREE;"), "{out}");
        assert!(out.contains("let c=a+B;"), "{out}");
        assert!(out.contains("return { C: c, a: a };"), "{out}");
        assert!(out.contains("import{x} in a comment"), "{out}");
        assert!(as_function("import{A}from\"elsewhere\";", "X")
            .unwrap_err()
            .contains("elsewhere"));
    }

    #[test]
    fn the_vendored_modules_leave_no_import_or_export_behind() {
        let script = script();
        assert!(statements(script).unwrap().is_empty());
        for name in ["const THREE_CORE =", "const THREE =", "const THREE_ORBIT ="] {
            assert!(script.contains(name), "{name}");
        }
        // Re-exported through three.module.min.js: the core's classes reach `THREE`.
        assert!(script.contains("Mesh: THREE_CORE."));
        assert!(script.contains("WebGLRenderer: "));
        // Inside <script>, "</script" would close the element.
        assert!(!script.to_ascii_lowercase().contains("</script"));
    }
}
