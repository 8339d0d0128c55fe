//! The hand-written C header against the Rust source: every exported
//! function, `#[repr(C)]` struct, opaque handle, type alias and `FLEXLOOP_*`
//! constant of src/lib.rs is turned into its C declaration here, and the
//! header must declare exactly that set, token for token. (cbindgen is not
//! available offline; this is the check it would give.)

const RUST: &str = include_str!("../src/lib.rs");
const HEADER: &str = include_str!("../include/flexloop_control.h");

/// Identifiers, numbers and string literals as single tokens; any other
/// non-space character alone.
fn tokens(s: &str) -> Vec<String> {
    let c: Vec<char> = s.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let start = i;
        if ch.is_whitespace() {
            i += 1;
            continue;
        } else if ch.is_alphanumeric() || ch == '_' {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                i += 1;
            }
        } else if ch == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else {
            i += 1;
        }
        out.push(c[start..i.min(c.len())].iter().collect());
    }
    out
}

/// Drops `//` comments (outside string literals) and, for C, `/* */` ones.
fn strip_comments(s: &str) -> String {
    let c: Vec<char> = s.chars().collect();
    let mut out = String::new();
    let (mut i, mut in_str) = (0, false);
    while i < c.len() {
        if in_str {
            out.push(c[i]);
            if c[i] == '\\' && i + 1 < c.len() {
                out.push(c[i + 1]);
                i += 1;
            } else if c[i] == '"' {
                in_str = false;
            }
            i += 1;
        } else if c[i] == '"' {
            in_str = true;
            out.push('"');
            i += 1;
        } else if c[i..].starts_with(&['/', '/']) {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i..].starts_with(&['/', '*']) {
            i += 2;
            while i + 1 < c.len() && !(c[i] == '*' && c[i + 1] == '/') {
                i += 1;
            }
            i += 2;
            out.push(' ');
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// Index just past the bracket closing the one at `open`.
fn close(t: &[String], open: usize) -> usize {
    let mut depth = 0i32;
    for (k, tok) in t.iter().enumerate().skip(open) {
        match tok.as_str() {
            "(" | "[" | "{" | "<" => depth += 1,
            ")" | "]" | "}" | ">" => depth -= 1,
            _ => {}
        }
        if depth == 0 {
            return k + 1;
        }
    }
    panic!("unbalanced brackets after token {open}");
}

/// Splits at top-level commas, dropping empty pieces (a trailing comma).
fn split_commas(t: &[String]) -> Vec<&[String]> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (k, tok) in t.iter().enumerate() {
        match tok.as_str() {
            "(" | "[" | "{" | "<" => depth += 1,
            ")" | "]" | "}" | ">" => depth -= 1,
            "," if depth == 0 => {
                out.push(&t[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    out.push(&t[start..]);
    out.into_iter().filter(|p| !p.is_empty()).collect()
}

fn c_scalar(t: &str) -> String {
    match t {
        "f64" => "double",
        "f32" => "float",
        "u8" => "uint8_t",
        "u16" => "uint16_t",
        "u32" => "uint32_t",
        "u64" => "uint64_t",
        "i8" => "int8_t",
        "i16" => "int16_t",
        "i32" => "int32_t",
        "i64" => "int64_t",
        "usize" => "size_t",
        "isize" => "ptrdiff_t",
        "bool" => "bool",
        "c_char" => "char",
        "c_void" => "void",
        "c_int" => "int",
        other => other,
    }
    .to_string()
}

/// The C spelling of a Rust type (no declarator).
fn c_type(t: &[String]) -> String {
    match t {
        [star, q, rest @ ..] if star == "*" && q == "mut" => format!("{} *", c_type(rest)),
        [star, q, rest @ ..] if star == "*" && q == "const" => {
            format!("const {} *", c_type(rest))
        }
        [one] => c_scalar(one),
        _ => panic!("no C spelling for Rust type {}", t.join(" ")),
    }
}

/// `TYPE name`, with arrays (fields) and pointers to arrays (parameters,
/// which C spells as arrays) as C declares them.
fn c_decl(t: &[String], name: &str) -> String {
    let array = |inner: &[String]| -> (String, String) {
        // [T ; N]
        let semi = inner.iter().position(|x| x == ";").expect("array type");
        (
            c_type(&inner[1..semi]),
            inner[semi + 1..inner.len() - 1].join(" "),
        )
    };
    match t {
        [first, ..] if first == "[" => {
            let (ty, n) = array(t);
            format!("{ty} {name}[{n}]")
        }
        [star, q, rest @ ..] if star == "*" && rest.first().is_some_and(|x| x == "[") => {
            let (ty, n) = array(rest);
            let cq = if q == "const" { "const " } else { "" };
            format!("{cq}{ty} {name}[{n}]")
        }
        _ => format!("{} {name}", c_type(t)),
    }
}

/// `name : TYPE` (optionally after `pub`) as a C declaration.
fn c_binding(p: &[String]) -> String {
    let p = if p.first().is_some_and(|x| x == "pub") {
        &p[1..]
    } else {
        p
    };
    assert_eq!(p.get(1).map(String::as_str), Some(":"), "{}", p.join(" "));
    c_decl(&p[2..], &p[0])
}

/// The C declarations the Rust source exports, each as its C text.
fn declarations_from_rust(src: &str) -> Vec<String> {
    let t = tokens(&strip_comments(src));
    let mut out = Vec::new();
    let mut repr_c = false;
    let mut i = 0;
    while i < t.len() {
        let at = |k: usize| t.get(k).map(String::as_str).unwrap_or("");
        if at(i) == "#" && at(i + 1) == "[" {
            let end = close(&t, i + 1);
            repr_c |= t[i + 2..end - 1].join("") == "repr(C)";
            i = end;
            continue;
        }
        if at(i) == "pub" && at(i + 1) == "const" && at(i + 2).starts_with("FLEXLOOP_") {
            let eq = i + t[i..].iter().position(|x| x == "=").expect("=");
            let semi = i + t[i..].iter().position(|x| x == ";").expect(";");
            out.push(format!(
                "#define {} {}",
                at(i + 2),
                t[eq + 1..semi].join(" ")
            ));
            i = semi;
        } else if at(i) == "pub" && at(i + 1) == "type" {
            let semi = i + t[i..].iter().position(|x| x == ";").expect(";");
            out.push(format!("typedef {}", c_decl(&t[i + 4..semi], at(i + 2))));
            i = semi;
        } else if at(i) == "pub" && at(i + 1) == "struct" {
            let name = at(i + 2);
            let end = close(&t, i + 3);
            if repr_c {
                let fields: Vec<String> = split_commas(&t[i + 4..end - 1])
                    .into_iter()
                    .map(|f| format!("{};", c_binding(f)))
                    .collect();
                out.push(format!(
                    "typedef struct {name} {{ {} }} {name}",
                    fields.join(" ")
                ));
            } else {
                out.push(format!("typedef struct {name} {name}"));
            }
            repr_c = false;
            i = end;
            continue;
        } else if at(i) == "extern" && at(i + 1) == "\"C\"" && at(i + 2) == "fn" {
            let name = at(i + 3);
            let end = close(&t, i + 4);
            let params: Vec<String> = split_commas(&t[i + 5..end - 1])
                .into_iter()
                .map(c_binding)
                .collect();
            let params = if params.is_empty() {
                "void".to_string()
            } else {
                params.join(", ")
            };
            let ret = if at(end) == "-" && at(end + 1) == ">" {
                let body = end + t[end..].iter().position(|x| x == "{").expect("body");
                c_type(&t[end + 2..body])
            } else {
                "void".into()
            };
            out.push(format!("{ret} {name}({params})"));
            i = end;
        }
        if matches!(at(i), ";" | "}") {
            repr_c = false;
        }
        i += 1;
    }
    out
}

/// The header's declarations: `FLEXLOOP_*` defines, and every statement
/// outside the `__cplusplus` guards and other preprocessor lines.
fn declarations_from_header(h: &str) -> Vec<String> {
    let mut body = String::new();
    let mut out = Vec::new();
    let mut in_cplusplus = false;
    for line in strip_comments(h).lines() {
        let l = line.trim();
        if l.starts_with("#ifdef __cplusplus") {
            in_cplusplus = true;
        } else if in_cplusplus {
            in_cplusplus = !l.starts_with("#endif");
        } else if let Some(def) = l.strip_prefix("#define ") {
            let parts: Vec<&str> = def.split_whitespace().collect();
            if parts.len() > 1 {
                out.push(format!("#define {}", parts.join(" ")));
            }
        } else if !l.starts_with('#') {
            body.push_str(line);
            body.push('\n');
        }
    }
    let t = tokens(&body);
    let (mut depth, mut start) = (0i32, 0);
    for (k, tok) in t.iter().enumerate() {
        match tok.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            ";" if depth == 0 => {
                out.push(t[start..k].join(" "));
                start = k + 1;
            }
            _ => {}
        }
    }
    assert!(
        t[start..].is_empty(),
        "unterminated: {}",
        t[start..].join(" ")
    );
    out
}

/// What each side declares that the other does not, in canonical tokens.
fn mismatch(rust: &str, header: &str) -> (Vec<String>, Vec<String>) {
    let canon = |v: Vec<String>| -> Vec<String> {
        let mut v: Vec<String> = v.iter().map(|d| tokens(d).join(" ")).collect();
        v.sort();
        v
    };
    let r = canon(declarations_from_rust(rust));
    let h = canon(declarations_from_header(header));
    let only_rust = r.iter().filter(|d| !h.contains(d)).cloned().collect();
    let only_header = h.iter().filter(|d| !r.contains(d)).cloned().collect();
    (only_rust, only_header)
}

#[test]
fn header_declares_exactly_what_the_crate_exports() {
    let decls = declarations_from_rust(RUST);
    // The parser found the API (a parser that finds nothing agrees with
    // any header).
    for name in [
        "flexloop_controller_init",
        "flexloop_controller_step",
        "flexloop_plant_step",
        "flexloop_error_message",
        "struct FlexloopMeasurement {",
        "struct FlexloopController FlexloopController",
        "#define FLEXLOOP_ERR_PANIC 19",
        "typedef int32_t FlexloopStatus",
    ] {
        assert!(
            decls.iter().any(|d| d.contains(name)),
            "{name} not found in src/lib.rs: {decls:#?}"
        );
    }
    let (only_rust, only_header) = mismatch(RUST, HEADER);
    assert!(
        only_rust.is_empty() && only_header.is_empty(),
        "include/flexloop_control.h is out of date.\n\
         in src/lib.rs, not in the header:\n  {}\n\
         in the header, not in src/lib.rs:\n  {}",
        only_rust.join("\n  "),
        only_header.join("\n  ")
    );
    let mut seen = std::collections::HashSet::new();
    for d in declarations_from_header(HEADER) {
        assert!(seen.insert(tokens(&d).join(" ")), "declared twice: {d}");
    }
}

#[test]
fn a_change_on_either_side_alone_is_caught() {
    let edits_rust = [
        (
            "t: f64,\n    m: *const FlexloopMeasurement",
            "t: f32,\n    m: *const FlexloopMeasurement",
        ),
        (
            "FLEXLOOP_ERR_REFERENCE: FlexloopStatus = 18",
            "FLEXLOOP_ERR_REFERENCE: FlexloopStatus = 20",
        ),
        (
            "    pub phi: f64,\n",
            "    pub phi: f64,\n    pub extra: u32,\n",
        ),
        (
            "pub extern \"C\" fn flexloop_controller_size() -> usize",
            "pub extern \"C\" fn flexloop_controller_size() -> u32",
        ),
    ];
    for (from, to) in edits_rust {
        assert!(RUST.contains(from), "edit target gone: {from}");
        let (a, b) = mismatch(&RUST.replacen(from, to, 1), HEADER);
        assert!(!a.is_empty() && !b.is_empty(), "not caught: {to}");
    }
    let edits_header = [
        ("const double torque[3]", "double torque[3]"),
        (
            "#define FLEXLOOP_FLAG_TORQUE_LIMITED 4",
            "#define FLEXLOOP_FLAG_TORQUE_LIMITED 16",
        ),
        ("    double switch_time;\n", ""),
        ("void flexloop_plant_destroy(FlexloopPlant *plant);", ""),
    ];
    for (from, to) in edits_header {
        assert!(HEADER.contains(from), "edit target gone: {from}");
        let (a, _) = mismatch(RUST, &HEADER.replacen(from, to, 1));
        assert!(!a.is_empty(), "not caught: {from} -> {to}");
    }
}
