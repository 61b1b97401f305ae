//! Downloading single Debian packages with `apt-get` through a private sources list, so that
//! nothing under /etc/apt or /var/lib/apt is changed and root is not needed.
//!
//! The mirror and release are taken from the machine's own sources (one-line
//! `sources.list` files and deb822 `.sources` files); only the components differ.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::tools::{self, Tool};
use crate::{DataError, Progress, io_err};

/// One enabled `deb` entry of the machine's apt sources.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SourceEntry {
    pub(crate) uris: Vec<String>,
    pub(crate) suites: Vec<String>,
    pub(crate) components: Vec<String>,
    /// The `Signed-By` value: a keyring path, or (deb822 only) an inline key whose
    /// continuation lines are kept as written.
    pub(crate) signed_by: Option<String>,
}

/// The archive to fetch from: a mirror URI and release (suite) of this machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Repository {
    pub(crate) uri: String,
    pub(crate) suite: String,
    pub(crate) signed_by: Option<String>,
}

/// Parses one-line style (`deb [options] uri suite components...`) sources.
pub(crate) fn parse_one_line(text: &str) -> Vec<SourceEntry> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(rest) = line
            .strip_prefix("deb")
            .filter(|r| r.starts_with([' ', '\t', '[']))
        else {
            continue; // empty, comment, deb-src
        };
        let mut rest = rest.trim_start();
        let mut signed_by = None;
        if let Some(opts) = rest.strip_prefix('[') {
            let Some(end) = opts.find(']') else { continue };
            for opt in opts[..end].split_whitespace() {
                if let Some(v) = opt.strip_prefix("signed-by=") {
                    signed_by = Some(v.to_string());
                }
            }
            rest = opts[end + 1..].trim_start();
        }
        let mut words = rest.split_whitespace();
        let (Some(uri), Some(suite)) = (words.next(), words.next()) else {
            continue;
        };
        out.push(SourceEntry {
            uris: vec![uri.to_string()],
            suites: vec![suite.to_string()],
            components: words.map(str::to_string).collect(),
            signed_by,
        });
    }
    out
}

/// Parses deb822 style (`.sources`) stanzas.
pub(crate) fn parse_deb822(text: &str) -> Vec<SourceEntry> {
    let mut out = Vec::new();
    for stanza in split_stanzas(text) {
        let field = |name: &str| {
            stanza
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case(name))
                .map(|(_, v)| v.clone())
        };
        let words = |name: &str| -> Vec<String> {
            field(name)
                .map(|v| v.split_whitespace().map(str::to_string).collect())
                .unwrap_or_default()
        };
        if !words("Types").iter().any(|t| t == "deb") {
            continue;
        }
        if field("Enabled").is_some_and(|v| v.trim().eq_ignore_ascii_case("no")) {
            continue;
        }
        let entry = SourceEntry {
            uris: words("URIs"),
            suites: words("Suites"),
            components: words("Components"),
            signed_by: field("Signed-By").filter(|v| !v.trim().is_empty()),
        };
        if !entry.uris.is_empty() && !entry.suites.is_empty() {
            out.push(entry);
        }
    }
    out
}

/// Splits deb822 text into stanzas of (field, value); continuation lines are appended to
/// the value after a newline, as written (leading space kept).
fn split_stanzas(text: &str) -> Vec<Vec<(String, String)>> {
    let mut stanzas = Vec::new();
    let mut cur: Vec<(String, String)> = Vec::new();
    for line in text.lines() {
        if line.trim().is_empty() {
            if !cur.is_empty() {
                stanzas.push(std::mem::take(&mut cur));
            }
            continue;
        }
        if line.starts_with('#') {
            continue;
        }
        if line.starts_with([' ', '\t']) {
            if let Some((_, v)) = cur.last_mut() {
                v.push('\n');
                v.push_str(line);
            }
            continue;
        }
        if let Some((k, v)) = line.split_once(':') {
            cur.push((k.trim().to_string(), v.trim().to_string()));
        }
    }
    if !cur.is_empty() {
        stanzas.push(cur);
    }
    stanzas
}

/// Picks the main archive of the running release: an entry whose suite is the release
/// codename (else a plain suite with no `-updates`/`-security` part) and that carries `main`.
pub(crate) fn choose(entries: &[SourceEntry], codename: Option<&str>) -> Option<Repository> {
    let pick = |want: &dyn Fn(&str) -> bool| {
        entries.iter().find_map(|e| {
            if !e.components.iter().any(|c| c == "main") {
                return None;
            }
            let suite = e.suites.iter().find(|s| want(s))?;
            let uri = e.uris.iter().find(|u| !u.contains("security"))?;
            Some(Repository {
                uri: uri.clone(),
                suite: suite.clone(),
                signed_by: e.signed_by.clone(),
            })
        })
    };
    if let Some(code) = codename.filter(|c| !c.is_empty())
        && let Some(r) = pick(&|s| s == code)
    {
        return Some(r);
    }
    pick(&|s| !s.contains(['-', '/']))
}

/// The release codename and whether this is Ubuntu (whose components differ), from os-release.
fn os_release() -> (Option<String>, bool) {
    let text = fs::read_to_string("/etc/os-release")
        .or_else(|_| fs::read_to_string("/usr/lib/os-release"))
        .unwrap_or_default();
    let mut codename = None;
    let mut ubuntu = false;
    for line in text.lines() {
        let Some((k, v)) = line.split_once('=') else {
            continue;
        };
        let v = v.trim().trim_matches('"');
        match k.trim() {
            "VERSION_CODENAME" => codename = Some(v.to_string()),
            "ID" | "ID_LIKE" if v.split_whitespace().any(|w| w == "ubuntu") => ubuntu = true,
            _ => {}
        }
    }
    (codename, ubuntu)
}

/// Reads the machine's apt sources and picks the archive to use.
pub(crate) fn system_repository() -> Result<Repository, DataError> {
    let mut entries = Vec::new();
    let mut files = vec![PathBuf::from("/etc/apt/sources.list")];
    if let Ok(dir) = fs::read_dir("/etc/apt/sources.list.d") {
        let mut more: Vec<PathBuf> = dir.filter_map(|e| e.ok().map(|e| e.path())).collect();
        more.sort();
        files.extend(more);
    }
    for f in files {
        let Ok(text) = fs::read_to_string(&f) else {
            continue;
        };
        match f.extension().and_then(|e| e.to_str()) {
            Some("list") => entries.extend(parse_one_line(&text)),
            Some("sources") => entries.extend(parse_deb822(&text)),
            _ => {}
        }
    }
    let (codename, _) = os_release();
    choose(&entries, codename.as_deref()).ok_or_else(|| DataError::Fetch {
        what: "an apt mirror".into(),
        attempts: vec![
            "no Debian or Ubuntu archive (an entry with component `main`) was found in \
             /etc/apt/sources.list or /etc/apt/sources.list.d"
                .into(),
        ],
    })
}

/// The archive area a package is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Area {
    /// Debian `main` (Ubuntu `main` and `universe`).
    Main,
    /// Debian `contrib` (Ubuntu `multiverse`).
    Contrib,
}

/// The components of `area` on this distribution.
fn components(area: Area) -> &'static [&'static str] {
    match (area, os_release().1) {
        (Area::Main, false) => &["main"],
        (Area::Main, true) => &["main", "universe"],
        (Area::Contrib, false) => &["contrib"],
        (Area::Contrib, true) => &["multiverse"],
    }
}

/// The deb822 text of the private sources list.
pub(crate) fn sources_text(repo: &Repository, components: &[&str]) -> String {
    // Only the package lists: no translations, AppStream data or contents.
    let mut s = format!(
        "Types: deb\nURIs: {}\nSuites: {}\nComponents: {}\nTargets: Packages\n",
        repo.uri,
        repo.suite,
        components.join(" ")
    );
    if let Some(key) = &repo.signed_by {
        s.push_str(&format!("Signed-By: {key}\n"));
    }
    s
}

fn is_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    fs::metadata("/proc/self")
        .map(|m| m.uid() == 0)
        .unwrap_or(false)
}

/// Downloads the `.deb` of `package` into `work` (a scratch folder) and returns its path.
pub(crate) fn download(
    package: &str,
    area: Area,
    work: &Path,
    progress: &dyn Progress,
) -> Result<PathBuf, DataError> {
    let apt = Tool::find(&[&["apt-get"]]).ok_or_else(|| DataError::ToolMissing {
        tool: "apt-get".into(),
    })?;
    let repo = system_repository()?;
    let state = work.join("apt");
    let dl = work.join("deb");
    for d in [
        state.join("lists/partial"),
        state.join("cache/archives/partial"),
        state.join("parts"),
        dl.clone(),
    ] {
        fs::create_dir_all(&d).map_err(|e| io_err(format!("creating {}", d.display()), e))?;
    }
    let list = state.join("omokage.sources");
    fs::write(&list, sources_text(&repo, components(area)))
        .map_err(|e| io_err(format!("writing {}", list.display()), e))?;
    let mut opts: Vec<String> = vec![
        format!("Dir::Etc::SourceList={}", list.display()),
        format!("Dir::Etc::SourceParts={}", state.join("parts").display()),
        format!("Dir::State::Lists={}", state.join("lists").display()),
        format!("Dir::Cache={}", state.join("cache").display()),
        "Acquire::Languages=none".into(),
    ];
    if is_root() {
        // The scratch folder is not readable by apt's sandbox user `_apt`.
        opts.push("APT::Sandbox::User=root".into());
    }
    let with_opts = |cmd: &mut Command| {
        for o in &opts {
            cmd.arg("-o").arg(o);
        }
    };
    progress.message(&format!(
        "Reading the package index of {} {} ({}) with apt-get...",
        repo.uri,
        repo.suite,
        components(area).join(" ")
    ));
    let mut cmd = apt.command();
    with_opts(&mut cmd);
    cmd.arg("update");
    tools::run(&mut cmd, tools::APT_UPDATE_TIMEOUT, progress)?;
    // apt-get update exits 0 even when an index could not be fetched (only warning): the
    // package list must be there.
    let lists = state.join("lists");
    let have_list = fs::read_dir(&lists)
        .map(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().contains("_Packages"))
        })
        .unwrap_or(false);
    if !have_list {
        return Err(DataError::Fetch {
            what: format!("the package index of {} {}", repo.uri, repo.suite),
            attempts: vec![format!(
                "`apt-get update` left no package list in {}",
                lists.display()
            )],
        });
    }

    progress.message(&format!(
        "Downloading the Debian package {package} with apt-get..."
    ));
    let mut cmd = apt.command();
    with_opts(&mut cmd);
    cmd.arg("download").arg(package).current_dir(&dl);
    tools::run(&mut cmd, tools::APT_DOWNLOAD_TIMEOUT, progress)?;
    let debs: Vec<PathBuf> = fs::read_dir(&dl)
        .map_err(|e| io_err(format!("reading {}", dl.display()), e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "deb"))
        .collect();
    let [deb] = debs.as_slice() else {
        return Err(DataError::Missing {
            file: format!("exactly one {package}_*.deb (found {})", debs.len()),
            package: package.into(),
        });
    };

    // apt checked the file against the signed index; check it again against what the index
    // says (size and SHA-256), so that nothing but that file is ever unpacked.
    let mut cmd = Tool::find(&[&["apt-cache"]])
        .ok_or_else(|| DataError::ToolMissing {
            tool: "apt-cache".into(),
        })?
        .command();
    with_opts(&mut cmd);
    cmd.arg("show").arg(package);
    let index = tools::run_output(&mut cmd, tools::LOCAL_TIMEOUT, false)?;
    let name = deb
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let Some((size, sha256)) = indexed_file(&index, &name) else {
        return Err(DataError::Format {
            file: deb.display().to_string(),
            message: format!("`apt-cache show {package}` lists no size and SHA-256 for it"),
        });
    };
    let actual = fs::metadata(deb)
        .map_err(|e| io_err(format!("reading {}", deb.display()), e))?
        .len();
    if actual != size {
        return Err(DataError::Format {
            file: deb.display().to_string(),
            message: format!("has {actual} bytes, the package index says {size}"),
        });
    }
    crate::verify_sha256(deb, &sha256)?;
    Ok(deb.clone())
}

/// The `Size` and `SHA256` of the stanza of `apt-cache show` output whose `Filename` ends
/// in `/file_name`.
pub(crate) fn indexed_file(show: &str, file_name: &str) -> Option<(u64, String)> {
    show.split("\n\n").find_map(|stanza| {
        let field = |name: &str| {
            stanza.lines().find_map(|l| {
                l.strip_prefix(name)
                    .and_then(|r| r.strip_prefix(':'))
                    .map(|v| v.trim().to_string())
            })
        };
        let filename = field("Filename")?;
        if filename.rsplit('/').next() != Some(file_name) {
            return None;
        }
        let sha = field("SHA256")?;
        if sha.len() != 64 || !sha.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        Some((field("Size")?.parse().ok()?, sha))
    })
}

/// Unpacks the files of a `.deb` into `dest` (`dpkg-deb -x`).
pub(crate) fn extract(deb: &Path, dest: &Path, progress: &dyn Progress) -> Result<(), DataError> {
    let dpkg = Tool::find(&[&["dpkg-deb"], &["dpkg"]]).ok_or_else(|| DataError::ToolMissing {
        tool: "dpkg-deb".into(),
    })?;
    let mut cmd = dpkg.command();
    cmd.arg("-x").arg(deb).arg(dest);
    tools::run(&mut cmd, tools::LOCAL_TIMEOUT, progress)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEB822: &str = "\
Types: deb
# http://snapshot.debian.org/archive/debian/20250520T000000Z
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb-src
URIs: http://example.org/src
Suites: bookworm
Components: main

Types: deb
URIs: http://mirror.example/debian
Suites: trixie
Components: main
Enabled: no
Signed-By:
 -----BEGIN PGP PUBLIC KEY BLOCK-----
 .
 abc
 -----END PGP PUBLIC KEY BLOCK-----
";

    #[test]
    fn parses_deb822() {
        let e = parse_deb822(DEB822);
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].uris, vec!["http://deb.debian.org/debian"]);
        assert_eq!(e[0].suites, vec!["bookworm", "bookworm-updates"]);
        assert_eq!(
            e[0].signed_by.as_deref(),
            Some("/usr/share/keyrings/debian-archive-keyring.gpg")
        );
        assert_eq!(e[1].suites, vec!["bookworm-security"]);
        let r = choose(&e, Some("bookworm")).unwrap();
        assert_eq!(r.uri, "http://deb.debian.org/debian");
        assert_eq!(r.suite, "bookworm");
        // Without a codename the plain suite is still found.
        assert_eq!(choose(&e, None).unwrap().suite, "bookworm");
    }

    #[test]
    fn keeps_inline_keys() {
        let text = DEB822.replace("Enabled: no\n", "");
        let e = parse_deb822(&text);
        let key = e[2].signed_by.as_deref().unwrap();
        assert!(key.starts_with("\n -----BEGIN PGP"), "{key:?}");
        let r = choose(&e[2..], Some("trixie")).unwrap();
        let s = sources_text(&r, &["main", "contrib"]);
        assert!(s.contains("Components: main contrib\n"));
        assert!(s.contains("Signed-By: \n -----BEGIN PGP PUBLIC KEY BLOCK-----\n .\n abc\n"));
    }

    #[test]
    fn finds_the_indexed_size_and_hash() {
        let show = "Package: p\nVersion: 2\nFilename: pool/main/p/p/p_2_all.deb\nSize: 10\n\
                    SHA256: 00000000000000000000000000000000000000000000000000000000000000ff\n\n\
                    Package: p\nVersion: 1\nFilename: pool/main/p/p/p_1_all.deb\nSize: 766428\n\
                    MD5sum: x\n\
                    SHA256: b93783792cc0cf0eeeed0df43ff710c6eb16170f0fa2ab55f39cae49b398e328\n";
        assert_eq!(
            indexed_file(show, "p_1_all.deb"),
            Some((
                766428,
                "b93783792cc0cf0eeeed0df43ff710c6eb16170f0fa2ab55f39cae49b398e328".into()
            ))
        );
        assert_eq!(indexed_file(show, "p_2_all.deb").unwrap().0, 10);
        assert_eq!(indexed_file(show, "all.deb"), None);
        assert_eq!(
            indexed_file("Filename: a/x.deb\nSize: 1\nSHA256: zz\n", "x.deb"),
            None
        );
    }

    #[test]
    fn parses_one_line() {
        let text = "\
# comment
deb http://ftp.jp.debian.org/debian/ bookworm main non-free-firmware
deb-src http://ftp.jp.debian.org/debian/ bookworm main
deb [arch=amd64 signed-by=/etc/apt/k.gpg] http://security.debian.org/debian-security bookworm-security main
deb https://packages.cloud.google.com/apt cloud-sdk-bookworm main
";
        let e = parse_one_line(text);
        assert_eq!(e.len(), 3);
        assert_eq!(e[1].signed_by.as_deref(), Some("/etc/apt/k.gpg"));
        let r = choose(&e, Some("bookworm")).unwrap();
        assert_eq!(r.uri, "http://ftp.jp.debian.org/debian/");
        assert_eq!(r.signed_by, None);
        let ubuntu = parse_one_line("deb http://archive.ubuntu.com/ubuntu noble main restricted\n");
        assert_eq!(choose(&ubuntu, Some("noble")).unwrap().suite, "noble");
        assert_eq!(choose(&[], Some("noble")), None);
    }
}
