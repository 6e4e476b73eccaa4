//! The page raters use: one self-contained HTML file (no internet, no build step) with the
//! study's id and playlists built in, and nothing of the key.

use super::Key;

/// The page's template (`assets/study/index.html`).
const TEMPLATE: &str = include_str!("../../../assets/study/index.html");

/// Where the study's data goes in the template.
const SLOT: &str = "/*NOD-STUDY*/null";

/// `index.html` for `key`: the page knows the study's id and each rater's codes, never which
/// clip or method a code is.
pub fn html(key: &Key) -> String {
    let data = serde_json::json!({ "study": key.study, "playlists": key.playlists });
    // Inside a <script>, `</` could end it: JSON allows `<\/`.
    let json = data.to_string().replace("</", "<\\/");
    TEMPLATE.replacen(SLOT, &json, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::{KEY_FORMAT, design};

    #[test]
    fn the_page_holds_the_playlists_and_nothing_of_the_key() {
        let methods = vec!["real".to_string(), "wobbler".to_string()];
        let (videos, playlists) = design(2, &methods, 3, 5).expect("design");
        let key = Key {
            format: KEY_FORMAT.into(),
            study: "s-1".into(),
            seed: 5,
            clips: vec!["clipA".into(), "clipB".into(), "clipP".into()],
            methods,
            seconds: 4.0,
            robot: None,
            videos,
            playlists,
            tokens: vec!["00112233445566778899aabbccddeeff".into(); 3],
        };
        let page = html(&key);
        assert!(!page.contains(SLOT));
        for code in &key.playlists[2] {
            assert!(page.contains(code.as_str()));
        }
        for secret in [
            "clipA",
            "wobbler",
            "off-sync",
            "repeat",
            "00112233445566778899",
        ] {
            assert!(!page.contains(secret), "{secret} is in the page");
        }
    }
}
