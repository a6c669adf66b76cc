//! The container image cannot be built here (no Docker daemon), so these
//! tests keep the Dockerfile, `.dockerignore` and the Kubernetes example
//! consistent with the repository: every COPY source exists and is in the
//! build context, and the Job runs the image the Dockerfile documents, on
//! files the image carries.

mod common;
use common::manifest;

fn read(p: &str) -> String {
    std::fs::read_to_string(manifest(p)).unwrap_or_else(|e| panic!("{p}: {e}"))
}

/// `.dockerignore` patterns (directory prefixes and `**/` suffix globs).
fn ignored(path: &str, patterns: &[String]) -> bool {
    patterns.iter().any(|p| {
        let p = p.trim_end_matches('/');
        if let Some(suffix) = p.strip_prefix("**/") {
            let suffix = suffix.trim_start_matches('*');
            path.split('/')
                .any(|c| c.ends_with(suffix) && !suffix.is_empty())
        } else {
            path == p || path.starts_with(&format!("{p}/"))
        }
    })
}

#[test]
fn every_dockerfile_copy_source_exists_and_is_in_the_context() {
    let dockerfile = read("Dockerfile");
    let patterns: Vec<String> = read(".dockerignore")
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(String::from)
        .collect();
    let mut sources = 0;
    for line in dockerfile.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.first() != Some(&"COPY") || words.iter().any(|w| w.starts_with("--from")) {
            continue;
        }
        for src in &words[1..words.len() - 1] {
            assert!(
                manifest(src).exists(),
                "Dockerfile copies {src}, which does not exist"
            );
            assert!(
                !ignored(src, &patterns),
                ".dockerignore excludes {src}, which the Dockerfile copies"
            );
            sources += 1;
        }
    }
    assert!(sources >= 8, "found only {sources} COPY sources");
    for needed in [
        "src",
        "envs",
        "assets",
        "Cargo.lock",
        "build.rs",
        "python/Cargo.toml",
    ] {
        assert!(
            dockerfile
                .lines()
                .any(|l| l.starts_with("COPY ") && l.split_whitespace().any(|w| w == needed)),
            "the Dockerfile does not copy {needed}"
        );
    }
    assert!(dockerfile.contains("cargo build --release --locked"));
}

#[test]
fn the_kubernetes_job_runs_the_documented_image_on_files_it_carries() {
    let job = read("assets/k8s/matrix-job.yaml");
    let dockerfile = read("Dockerfile");
    let image = job
        .lines()
        .find_map(|l| l.trim().strip_prefix("image: "))
        .expect("an image: line")
        .trim();
    assert!(
        dockerfile.contains(&format!("docker build -t {image} .")),
        "the Dockerfile does not document building {image}"
    );
    assert!(dockerfile.contains("COPY assets /app/assets"));
    for word in job.split_whitespace() {
        let word = word.trim_end_matches(['.', ',', ';', '"']);
        if let Some(rel) = word.strip_prefix("/app/") {
            assert!(
                manifest(rel).exists(),
                "the Job uses {word}, but {rel} is not in the repository"
            );
        }
    }
}
