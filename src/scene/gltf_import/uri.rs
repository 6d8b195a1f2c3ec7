//! Where a glTF's buffers and images come from: `data:` URIs (base64) and files beside the
//! model, refusing network URIs and, unless allowed, paths outside the model's folder.

use super::*;

/// Decodes the base64 of a `data:` URI (RFC 4648, the standard alphabet or the URL-safe one,
/// padding optional, white space ignored), with the `base64` crate.
pub(super) fn base64_decode(s: &str) -> Option<Vec<u8>> {
    use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
    use base64::Engine as _;
    let lenient = GeneralPurposeConfig::new()
        .with_decode_padding_mode(DecodePaddingMode::Indifferent)
        .with_decode_allow_trailing_bits(true);
    let clean: String = s.chars().filter(|c| !c.is_ascii_whitespace()).collect();
    GeneralPurpose::new(&base64::alphabet::STANDARD, lenient)
        .decode(&clean)
        .or_else(|_| GeneralPurpose::new(&base64::alphabet::URL_SAFE, lenient).decode(&clean))
        .ok()
}

/// Resolves a URI to bytes: `data:` URIs, or a file relative to the model's folder. Refuses
/// network URIs, and paths outside the folder unless allowed.
pub(super) fn load_uri(uri: &str, base: &Path, path: &Path, opts: &ImportOptions) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest.split_once(";base64,").ok_or_else(|| fmt_err(path, "data: URI is not base64"))?;
        return base64_decode(data).ok_or_else(|| fmt_err(path, "data: URI has invalid base64"));
    }
    if uri.contains("://") {
        return Err(fmt_err(path, format!("refusing network URI {uri:?}: relight does not access the network; download the file next to the model")));
    }
    let decoded = percent_decode(uri);
    let rel = Path::new(&decoded);
    if !opts.allow_outside
        && (rel.is_absolute() || rel.components().any(|c| matches!(c, std::path::Component::ParentDir)))
    {
        return Err(fmt_err(
            path,
            format!("refusing URI {uri:?} outside the model's folder (pass --allow-outside-files to allow)"),
        ));
    }
    let full = base.join(rel);
    if !opts.allow_outside {
        // The fence on the file itself, not only its name: a link inside the folder may point
        // anywhere.
        let folder = std::fs::canonicalize(if base.as_os_str().is_empty() { Path::new(".") } else { base });
        if let (Ok(folder), Ok(target)) = (folder, std::fs::canonicalize(&full)) {
            if !target.starts_with(&folder) {
                return Err(fmt_err(
                    path,
                    format!("refusing URI {uri:?}: it links to {}, outside the model's folder (pass --allow-outside-files to allow)", target.display()),
                ));
            }
        }
    }
    crate::input::read_input(&full)
}

/// A URI's percent-encoded bytes decoded (RFC 3986; an invalid escape is kept as it is),
/// as text.
pub(super) fn percent_decode(s: &str) -> String {
    percent_encoding::percent_decode_str(s).decode_utf8_lossy().into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_uris_and_percent_escapes_decode() {
        let bytes: Vec<u8> = (0u8..=255).collect();
        use base64::Engine as _;
        let std = base64::engine::general_purpose::STANDARD.encode(&bytes);
        let url = base64::engine::general_purpose::URL_SAFE_NO_PAD.encode(&bytes);
        assert_eq!(base64_decode(&std).as_deref(), Some(&bytes[..]));
        assert_eq!(base64_decode(&url).as_deref(), Some(&bytes[..]), "URL-safe, unpadded");
        let wrapped: String =
            std.as_bytes().chunks(76).map(|c| std::str::from_utf8(c).unwrap()).collect::<Vec<_>>().join("\r\n");
        assert_eq!(base64_decode(&wrapped).as_deref(), Some(&bytes[..]), "line breaks");
        assert_eq!(base64_decode("AAEC").as_deref(), Some(&[0u8, 1, 2][..]));
        assert_eq!(base64_decode("A*EC"), None);
        assert_eq!(percent_decode("my%20model/tex%C3%A9.png"), "my model/texé.png");
        assert_eq!(percent_decode("100%zz%2"), "100%zz%2", "invalid escapes stay as they are");
    }
}
