//! The workspace's one escaper of XML text and attribute values written by hand (the JUnit
//! file of `verify`, the SSP files of the master); `modelDescription.xml` is written through
//! quick-xml, which escapes its attributes itself.

/// `s` with the five predefined entities: `&` `<` `>` `"` `'` as `&amp;` `&lt;` `&gt;`
/// `&quot;` `&apos;`; nothing else changes (valid in element content and in attribute values
/// in either quote).
///
/// ```
/// assert_eq!(nsa_fmi2::escape_xml("a <b> & 'c' \"d\""), "a &lt;b&gt; &amp; &apos;c&apos; &quot;d&quot;");
/// ```
pub fn escape_xml(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}
