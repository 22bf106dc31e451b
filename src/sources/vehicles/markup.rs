//! Just enough XML for the game files the vehicle importer reads (Trigger Rally's
//! `.vehicle`, 0 A.D.'s actors): the attributes of every element with a given tag and
//! the text of simple `<tag>text</tag>` elements, comments skipped. Entities other than
//! the five predefined ones are left as written. Imports: nothing of the crate.

use std::collections::BTreeMap;

/// The text with `<!-- … -->` comments removed.
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find("<!--") {
        out.push_str(&rest[..i]);
        match rest[i + 4..].find("-->") {
            Some(j) => rest = &rest[i + 4 + j + 3..],
            None => return out,
        }
    }
    out.push_str(rest);
    out
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Every `<tag …>` element in document order: its byte offset in the comment-free text
/// and its attributes. An attribute without a quoted value ends the element's list.
pub fn elements(text: &str, tag: &str) -> Vec<(usize, BTreeMap<String, String>)> {
    let text = strip_comments(text);
    let open = format!("<{tag}");
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = text[from..].find(&open) {
        let start = from + i;
        let after = start + open.len();
        from = after;
        // The tag name must end here (`<wheel` must not match `<wheelmodel`).
        match text[after..].chars().next() {
            Some(c) if c.is_whitespace() || c == '>' || c == '/' => {}
            _ => continue,
        }
        let end = text[after..].find('>').map_or(text.len(), |j| after + j);
        out.push((start, attributes(&text[after..end])));
    }
    out
}

fn attributes(mut s: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    loop {
        s = s.trim_start();
        let Some(eq) = s.find('=') else { break };
        let name = s[..eq].trim().to_string();
        let rest = s[eq + 1..].trim_start();
        let Some(q) = rest.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            break;
        };
        let Some(close) = rest[1..].find(q) else {
            break;
        };
        out.insert(name, unescape(&rest[1..1 + close]));
        s = &rest[close + 2..];
    }
    out
}

/// The texts of every `<tag>text</tag>` element, trimmed, in document order.
pub fn texts(text: &str, tag: &str) -> Vec<String> {
    let text = strip_comments(text);
    let (open, close) = (format!("<{tag}>"), format!("</{tag}>"));
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = text[from..].find(&open) {
        let start = from + i + open.len();
        let Some(j) = text[start..].find(&close) else {
            break;
        };
        out.push(unescape(text[start..start + j].trim()));
        from = start + j + close.len();
    }
    out
}

/// Whether the text has a `<tag>` or `<tag/>` element (outside comments).
pub fn has_element(text: &str, tag: &str) -> bool {
    !elements(text, tag).is_empty()
}

/// A comma- or space-separated list of numbers (`"0.65, 1.3, -0.15"`).
pub fn numbers(s: &str) -> Option<Vec<f32>> {
    s.split([',', ' ', '\t'])
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f32>().ok().filter(|x| x.is_finite()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attributes_texts_and_comments() {
        let x = r#"<a><!-- <wheel pos="9"/> --><wheelmodel x="1"/>
            <wheel drive="1.0" pos="0.65, 1.3, -0.15" name='a &amp; b'/>
            <wheel pos="1 2 3">
            <mesh> structural/x.dae </mesh><float/><mesh>b</mesh></a>"#;
        let w = elements(x, "wheel");
        assert_eq!(w.len(), 2);
        assert_eq!(w[0].1["pos"], "0.65, 1.3, -0.15");
        assert_eq!(w[0].1["name"], "a & b");
        assert_eq!(numbers(&w[1].1["pos"]), Some(vec![1.0, 2.0, 3.0]));
        assert!(w[0].0 < w[1].0);
        assert_eq!(texts(x, "mesh"), ["structural/x.dae", "b"]);
        assert!(has_element(x, "float") && !has_element(x, "flo"));
        assert_eq!(numbers("1, x"), None);
        assert_eq!(numbers("1, nan"), None);
    }
}
