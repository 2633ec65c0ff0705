//! The page itself: one HTML file that holds everything it needs, so it opens offline from a
//! disk, a mail attachment or a CI artefact with no request of any kind. The template, the
//! page's style and script (`assets/`) and three.js (`vendor/three/`, MIT, see its LICENSE)
//! are embedded in the binary with `include_str!`; the data is one JSON blob in a
//! `<script type="application/json">` element, with every `<` written `\u003c` so no text in
//! it can close the element.

use crate::scene::Scene;

/// The page's skeleton, with `{{TITLE}}`, `{{CSS}}`, `{{THREE}}`, `{{DATA}}` and `{{JS}}`.
const TEMPLATE: &str = include_str!("../assets/page.html");
/// The page's style.
const CSS: &str = include_str!("../assets/view.css");
/// The page's script: draws a [`Scene`] with three.js.
const JS: &str = include_str!("../assets/view.js");
/// three.js r187 and its OrbitControls, bundled and minified (`vendor/three/build.sh`).
pub const THREE_JS: &str = include_str!("../vendor/three/three.min.js");
/// three.js's license, shipped beside the bundle.
pub const THREE_LICENSE: &str = include_str!("../vendor/three/LICENSE");

/// The placeholders of [`TEMPLATE`], in the order they occur.
const SLOTS: [&str; 5] = ["{{TITLE}}", "{{CSS}}", "{{THREE}}", "{{DATA}}", "{{JS}}"];

/// The scene as JSON that is safe inside a `<script>` element.
pub fn data_json(scene: &Scene) -> String {
    serde_json::to_string(scene)
        .expect("a scene of numbers and strings serialises")
        .replace('<', "\\u003c")
}

/// The complete HTML page for `scene`.
pub fn render(scene: &Scene) -> String {
    let data = data_json(scene);
    let title = pgl_report::svg::escape(&format!("pgl-qmix view: {}", scene.title));
    let fill = [title.as_str(), CSS, THREE_JS, data.as_str(), JS];
    let mut out =
        String::with_capacity(TEMPLATE.len() + fill.iter().map(|f| f.len()).sum::<usize>());
    let mut rest = TEMPLATE;
    // Slots are filled in one pass, so a placeholder-like text inside a filling stays as is.
    for (slot, value) in SLOTS.iter().zip(fill) {
        let (head, tail) = rest
            .split_once(slot)
            .expect("the template has every slot, in order");
        out.push_str(head);
        out.push_str(value);
        rest = tail;
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_scripts_cannot_close_their_element() {
        for (name, text) in [
            ("three.min.js", THREE_JS),
            ("view.js", JS),
            ("view.css", CSS),
        ] {
            let lower = text.to_ascii_lowercase();
            assert!(
                !lower.contains("</script") && !lower.contains("</style"),
                "{name}"
            );
            assert!(!lower.contains("<!--"), "{name}");
        }
        assert!(THREE_LICENSE.contains("MIT License"));
        assert!(THREE_JS.contains("three.js r187"));
    }

    #[test]
    fn the_template_has_every_slot_once_in_order() {
        let mut at = 0;
        for s in SLOTS {
            assert_eq!(TEMPLATE.matches(s).count(), 1, "{s}");
            let i = TEMPLATE.find(s).unwrap();
            assert!(i >= at, "{s} out of order");
            at = i;
        }
    }

    #[test]
    fn the_page_makes_no_network_request() {
        // Nothing in the page points outside it: no URL scheme that fetches, no src/href
        // attributes at all (three.js's own code mentions URLs in strings and comments, e.g.
        // its docs and the w3.org XML namespaces it never fetches; it loads nothing by itself).
        let own = format!("{TEMPLATE}{CSS}{JS}");
        for needle in [
            "http://",
            "https://",
            "src=",
            "href=",
            "@import",
            "url(",
            "fetch(",
            "XMLHttpRequest",
        ] {
            assert!(!own.contains(needle), "{needle}");
        }
    }
}
