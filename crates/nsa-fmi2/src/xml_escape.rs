//! The one XML escaper of the workspace, for the XML written by hand rather than through
//! `xml_write` (feature `export`, whose quick-xml writer escapes its attribute values itself):
//! the SSD of `nsa_master::ssp`, and any other report written as XML.

use std::borrow::Cow;

/// `text` with `&`, `<`, `>`, `"` and `'` written as `&amp;`, `&lt;`, `&gt;`, `&quot;` and
/// `&apos;` (and a carriage return as `&#13;`, which XML's end-of-line normalisation would
/// otherwise read as a line feed): safe in element text and in attribute values of either
/// quote. quick-xml's `escape`, the library `xml_write` writes with; borrowed when there is
/// nothing to escape.
pub fn xml_escape(text: &str) -> Cow<'_, str> {
    quick_xml::escape::escape(text)
}

#[cfg(test)]
mod tests {
    use super::xml_escape;

    #[test]
    fn escapes_the_five_entities_and_round_trips() {
        let raw = "a<b & c>\"d\" 'e'\r";
        let e = xml_escape(raw);
        assert_eq!(e, "a&lt;b &amp; c&gt;&quot;d&quot; &apos;e&apos;&#13;");
        assert_eq!(quick_xml::escape::unescape(&e).unwrap(), raw);
        assert!(matches!(
            xml_escape("plain.q_l[1]"),
            std::borrow::Cow::Borrowed(_)
        ));
    }
}
