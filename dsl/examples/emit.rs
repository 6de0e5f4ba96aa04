fn main() {
    let path = std::env::args().nth(1).unwrap();
    let file = liectl_dsl::source::SourceFile::read(std::path::Path::new(&path)).unwrap();
    let c = liectl_dsl::compile(&file, &Default::default())
        .unwrap_or_else(|d| panic!("{}", liectl_dsl::diag::render_plain(&file, d.iter())));
    print!("{}", liectl_dsl::emit::file(&c, &path, None).unwrap());
}
