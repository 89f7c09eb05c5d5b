//! A small well-formedness check for the SVG documents: every element closed in order, one
//! `<svg>` root with nothing but whitespace around it, quoted attributes, entities only.

/// Element names in document order (opening tags), or a message saying what is wrong.
pub fn check(doc: &str) -> Result<Vec<String>, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut opened = Vec::new();
    let mut roots = 0;
    let mut rest = doc;
    let mut offset = 0;
    while let Some(start) = rest.find('<') {
        let text = &rest[..start];
        check_text(text, offset)?;
        if stack.is_empty() && !text.trim().is_empty() {
            return Err(format!("text outside the root at byte {offset}: {text:?}"));
        }
        let Some(len) = rest[start..].find('>') else {
            return Err(format!("unterminated tag at byte {}", offset + start));
        };
        let tag = &rest[start + 1..start + len];
        if !tag.matches('"').count().is_multiple_of(2) {
            return Err(format!("unbalanced quotes in <{tag}>"));
        }
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some(open) if open == name => {}
                other => return Err(format!("</{name}> closes {other:?}")),
            }
        } else if !tag.starts_with('?') && !tag.starts_with('!') {
            let name: String = tag
                .chars()
                .take_while(|c| !c.is_whitespace() && *c != '/')
                .collect();
            if name.is_empty() {
                return Err(format!("empty tag name at byte {}", offset + start));
            }
            if stack.is_empty() {
                roots += 1;
            }
            opened.push(name.clone());
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        offset += start + len + 1;
        rest = &rest[start + len + 1..];
    }
    check_text(rest, offset)?;
    if !rest.trim().is_empty() {
        return Err(format!("text after the root: {rest:?}"));
    }
    if !stack.is_empty() {
        return Err(format!("unclosed elements {stack:?}"));
    }
    if roots != 1 || opened.first().map(String::as_str) != Some("svg") {
        return Err(format!("{roots} roots, first element {:?}", opened.first()));
    }
    Ok(opened)
}

/// Character data: every `&` starts one of XML's predefined entities.
fn check_text(text: &str, offset: usize) -> Result<(), String> {
    for (i, _) in text.match_indices('&') {
        let tail = &text[i..];
        if !["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
            .iter()
            .any(|e| tail.starts_with(e))
        {
            return Err(format!("bare & at byte {}", offset + i));
        }
    }
    Ok(())
}

/// Asserts `doc` is well formed and has no non-finite number in it.
pub fn assert_svg(doc: &str) -> Vec<String> {
    let elements = check(doc).unwrap_or_else(|e| panic!("malformed SVG: {e}\n{doc}"));
    for bad in ["NaN", "inf"] {
        assert!(!doc.contains(bad), "SVG contains {bad:?}");
    }
    elements
}

/// The text content of every `<text ...>` element whose opening tag contains `attr`.
pub fn texts_with(doc: &str, attr: &str) -> Vec<String> {
    doc.split("<text ")
        .skip(1)
        .filter_map(|rest| {
            let (tag, after) = rest.split_once('>')?;
            let (content, _) = after.split_once("</text>")?;
            tag.contains(attr).then(|| content.to_string())
        })
        .collect()
}

#[test]
fn the_checker_rejects_broken_documents() {
    assert!(check("<svg><g></g></svg>").is_ok());
    assert!(check("<svg><g></svg>").is_err(), "misnested");
    assert!(check("<svg><g>").is_err(), "unclosed");
    assert!(check("<svg/><svg/>").is_err(), "two roots");
    assert!(check("<g></g>").is_err(), "root is not svg");
    assert!(check("<svg>a & b</svg>").is_err(), "bare ampersand");
    assert!(check("<svg x=\"1></svg>").is_err(), "unbalanced quote");
    assert!(check("<svg></svg>trailing").is_err(), "text after the root");
}
