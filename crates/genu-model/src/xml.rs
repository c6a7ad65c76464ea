//! A small XML element tree with line numbers, so that import errors can name
//! the element and the line where they occur.

use quick_xml::events::Event;
use quick_xml::Reader;

/// One XML element: tag, `name` attribute, text content, children, and the
/// line where its start tag stands (1-based).
#[derive(Debug, Clone)]
pub struct Element {
    /// Element tag.
    pub tag: String,
    /// Value of the `name` attribute, if any.
    pub name: Option<String>,
    /// Text content (untrimmed; see `child_text`).
    pub text: String,
    /// Child elements in document order.
    pub children: Vec<Element>,
    /// Line of the start tag (1-based).
    pub line: usize,
}

/// Why an XML document could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct XmlError {
    /// Line of the error (1-based).
    pub line: usize,
    /// What the reader reports.
    pub message: String,
}

impl Element {
    /// The first child with this tag.
    pub fn child(&self, tag: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.tag == tag)
    }

    /// All children with this tag.
    pub fn children_named<'a>(&'a self, tag: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.tag == tag)
    }

    /// The trimmed text of the first child with this tag.
    pub fn child_text(&self, tag: &str) -> Option<&str> {
        self.child(tag).map(|c| c.text.trim())
    }

    /// The element's `name` attribute, or its tag when it has none.
    pub fn label(&self) -> String {
        match &self.name {
            Some(n) => format!("<{} name=\"{}\">", self.tag, n),
            None => format!("<{}>", self.tag),
        }
    }

    /// The objects of a `<XSet><objects>...</objects></XSet>`-style set, or
    /// the children themselves where the set has no `objects` wrapper.
    pub fn objects(&self) -> &[Element] {
        match self.child("objects") {
            Some(o) => &o.children,
            None => &self.children,
        }
    }
}

fn line_of(text: &str, byte: usize) -> usize {
    let end = byte.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Parses a whole document and returns its root element.
pub fn parse(text: &str) -> Result<Element, XmlError> {
    let mut reader = Reader::from_str(text);
    // Lines are counted incrementally: positions only grow.
    let (mut seen, mut line) = (0usize, 1usize);
    let mut line_at = |byte: usize| {
        let end = byte.min(text.len());
        if end > seen {
            line += text.as_bytes()[seen..end]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            seen = end;
        }
        line
    };
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let pos = reader.buffer_position() as usize;
        let ev = reader.read_event().map_err(|e| XmlError {
            line: line_of(text, reader.error_position() as usize),
            message: e.to_string(),
        })?;
        match ev {
            Event::Start(e) | Event::Empty(e) if root.is_some() && stack.is_empty() => {
                let tag = e.name().as_ref().to_string();
                return Err(XmlError {
                    line: line_at(pos),
                    message: format!("content <{tag}> after the root element"),
                });
            }
            Event::Start(e) => stack.push(start_element(&e, line_at(pos))?),
            Event::Empty(e) => {
                let el = start_element(&e, line_at(pos))?;
                close(&mut stack, &mut root, el);
            }
            Event::End(_) => {
                let el = stack.pop().ok_or_else(|| XmlError {
                    line: line_at(pos),
                    message: "unexpected closing tag".into(),
                })?;
                close(&mut stack, &mut root, el);
            }
            Event::Text(t) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&t.xml10_content());
                }
            }
            Event::CData(t) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&t.xml10_content());
                }
            }
            Event::GeneralRef(r) => {
                if let Some(top) = stack.last_mut() {
                    let name = r.to_string();
                    let s = match name.as_str() {
                        "lt" => "<".to_string(),
                        "gt" => ">".to_string(),
                        "amp" => "&".to_string(),
                        "apos" => "'".to_string(),
                        "quot" => "\"".to_string(),
                        _ => match r.resolve_char_ref() {
                            Ok(Some(c)) => c.to_string(),
                            _ => {
                                return Err(XmlError {
                                    line: line_at(pos),
                                    message: format!("unknown entity &{name};"),
                                })
                            }
                        },
                    };
                    top.text.push_str(&s);
                }
            }
            Event::Eof => {
                if let Some(open) = stack.last() {
                    // Name the innermost open element and its nearest named ancestor.
                    let named = stack.iter().rev().skip(1).find(|e| e.name.is_some());
                    let within = named
                        .map(|e| format!(" within {} opened at line {}", e.label(), e.line))
                        .unwrap_or_default();
                    return Err(XmlError {
                        line: line_of(text, text.len()),
                        message: format!("the document ends inside {} opened at line {}{within} (truncated file?)", open.label(), open.line),
                    });
                }
                return root.ok_or_else(|| XmlError {
                    line: 1,
                    message: "no root element".into(),
                });
            }
            _ => {}
        }
    }
}

fn start_element(e: &quick_xml::events::BytesStart, line: usize) -> Result<Element, XmlError> {
    let tag = e.name().as_ref().to_string();
    let mut name = None;
    for a in e.attributes() {
        let a = a.map_err(|err| XmlError {
            line,
            message: format!("bad attribute in <{tag}>: {err}"),
        })?;
        if a.key.as_ref() == "name" {
            name = Some(a.value.to_string());
        }
    }
    Ok(Element {
        tag,
        name,
        text: String::new(),
        children: Vec::new(),
        line,
    })
}

fn close(stack: &mut [Element], root: &mut Option<Element>, el: Element) {
    match stack.last_mut() {
        Some(parent) => parent.children.push(el),
        None => *root = Some(el),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_nested_elements_with_lines() {
        let doc = "<a>\n <b name=\"x\">1 2</b>\n <c/>\n</a>";
        let root = parse(doc).unwrap();
        assert_eq!(root.tag, "a");
        let b = root.child("b").unwrap();
        assert_eq!(b.name.as_deref(), Some("x"));
        assert_eq!(b.text, "1 2");
        assert_eq!(b.line, 2);
        assert_eq!(root.child("c").unwrap().line, 3);
    }

    #[test]
    fn truncated_document_names_the_open_element() {
        let err = parse("<a>\n<b name=\"knee\">\n<c>1</c>\n").unwrap_err();
        assert!(err.message.contains("<b name=\"knee\">"), "{}", err.message);
        assert!(err.message.contains("line 2"), "{}", err.message);
    }
}
