pub struct FigureOpts {
    pub out: std::path::PathBuf,
    pub backend: crate::backends::BackendChoice,
    pub quick: bool,
}
