//! A file dialog drawn by egui on `std::fs`, so that it works on every platform and
//! under Xvfb, with no GTK or portal: folders first, then the files a purpose accepts;
//! click to choose, double-click to open, a typed name for saving. Folders that cannot
//! be read say why in the dialog instead of failing.

use eframe::egui;
use std::path::{Path, PathBuf};

/// What the chosen file is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// An OBJ or NFF scene to open.
    OpenScene,
    /// A session (settings JSON) to load.
    LoadSession,
    /// A session to save: the file may not exist yet.
    SaveSession,
}

impl Purpose {
    fn title(self) -> &'static str {
        match self {
            Purpose::OpenScene => "Open an OBJ or NFF scene",
            Purpose::LoadSession => "Load a session",
            Purpose::SaveSession => "Save the session as",
        }
    }

    fn action(self) -> &'static str {
        match self {
            Purpose::OpenScene | Purpose::LoadSession => "Open",
            Purpose::SaveSession => "Save",
        }
    }

    /// The extensions listed (lower case).
    pub fn extensions(self) -> &'static [&'static str] {
        match self {
            Purpose::OpenScene => &["obj", "nff"],
            Purpose::LoadSession | Purpose::SaveSession => &["json"],
        }
    }

    /// Whether `path` is a file this purpose lists.
    pub fn accepts(self, path: &Path) -> bool {
        path.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| self.extensions().contains(&e.to_ascii_lowercase().as_str()))
    }
}

/// One line of the listing.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    /// The file or folder name.
    pub name: String,
    /// Whether it is a folder.
    pub is_dir: bool,
}

/// The folders and accepted files of `dir`, folders first, each group by name
/// (hidden ones left out); or why it cannot be read.
pub fn list(dir: &Path, purpose: Purpose) -> Result<Vec<Entry>, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out: Vec<Entry> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                return None;
            }
            // Follows links, so a linked folder lists as a folder.
            let is_dir = e.path().is_dir();
            (is_dir || purpose.accepts(&e.path())).then_some(Entry { name, is_dir })
        })
        .collect();
    out.sort_by(|a, b| {
        b.is_dir
            .cmp(&a.is_dir)
            .then_with(|| a.name.to_lowercase().cmp(&b.name.to_lowercase()))
    });
    Ok(out)
}

/// An open dialog: its folder, listing, the chosen name and why the folder did not
/// list.
#[derive(Clone, Debug)]
pub struct FileDialog {
    /// What it is for.
    pub purpose: Purpose,
    /// The folder shown.
    pub dir: PathBuf,
    /// The folder field as typed.
    pub dir_text: String,
    /// The file name field.
    pub name: String,
    entries: Vec<Entry>,
    error: Option<String>,
}

impl FileDialog {
    /// A dialog for `purpose` starting at `start`: a folder, or a file whose folder
    /// is shown with its name filled in. A start that does not exist falls back to
    /// the working folder.
    pub fn new(purpose: Purpose, start: &Path) -> Self {
        let (dir, name) = if start.is_dir() {
            (start.to_path_buf(), String::new())
        } else {
            let parent = start
                .parent()
                .filter(|p| p.is_dir())
                .map(Path::to_path_buf)
                .or_else(|| std::env::current_dir().ok())
                .unwrap_or_else(|| PathBuf::from("."));
            let name = start
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            (parent, name)
        };
        let mut d = Self {
            purpose,
            dir_text: dir.display().to_string(),
            dir,
            name,
            entries: Vec::new(),
            error: None,
        };
        d.refresh();
        d
    }

    /// The listing of the folder shown.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Why the folder shown could not be listed.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Lists the folder again.
    pub fn refresh(&mut self) {
        match list(&self.dir, self.purpose) {
            Ok(e) => {
                self.entries = e;
                self.error = None;
            }
            Err(e) => {
                self.entries.clear();
                self.error = Some(e);
            }
        }
    }

    /// Shows folder `dir` (relative ones are taken from the folder shown).
    pub fn enter(&mut self, dir: &Path) {
        let dir = if dir.is_absolute() {
            dir.to_path_buf()
        } else {
            self.dir.join(dir)
        };
        // `..` and `.` are resolved where the folder exists, so the field stays short.
        self.dir = dir.canonicalize().unwrap_or(dir);
        self.dir_text = self.dir.display().to_string();
        self.refresh();
    }

    /// The file the dialog would return now: the name typed, in the folder shown.
    pub fn chosen(&self) -> Option<PathBuf> {
        let name = self.name.trim();
        (!name.is_empty()).then(|| self.dir.join(name))
    }

    /// Draws the dialog. Returns the chosen file once the user confirms it, and sets
    /// `open` to false when the dialog closes (confirmed or cancelled).
    pub fn show(&mut self, ctx: &egui::Context, open: &mut bool) -> Option<PathBuf> {
        let mut chosen = None;
        let mut window_open = *open;
        egui::Window::new(self.purpose.title())
            .id(egui::Id::unique("accelscope file dialog"))
            .open(&mut window_open)
            .collapsible(false)
            .default_size([460.0, 380.0])
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    if ui.button("Up").on_hover_text("The parent folder").clicked() {
                        if let Some(p) = self.dir.parent().map(Path::to_path_buf) {
                            self.enter(&p);
                        }
                    }
                    let field =
                        ui.add(egui::TextEdit::singleline(&mut self.dir_text).desired_width(300.0));
                    let typed = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                    if ui.button("Go").clicked() || typed {
                        let d = PathBuf::from(self.dir_text.trim());
                        self.enter(&d);
                    }
                });
                if let Some(e) = &self.error {
                    ui.colored_label(
                        egui::Color32::LIGHT_RED,
                        format!("cannot list this folder: {e}"),
                    );
                }
                let exts = self.purpose.extensions().join(", .");
                ui.weak(format!("folders and .{exts} files"));
                let mut enter = None;
                egui::ScrollArea::vertical()
                    .max_height(240.0)
                    .auto_shrink([false, false])
                    .show(ui, |ui| {
                        for e in &self.entries {
                            let label = if e.is_dir {
                                // egui's default fonts carry no folder icon.
                                format!("{}/", e.name)
                            } else {
                                e.name.clone()
                            };
                            let selected = !e.is_dir && self.name == e.name;
                            let r = ui.selectable_label(selected, label);
                            if e.is_dir {
                                if r.clicked() {
                                    enter = Some(PathBuf::from(&e.name));
                                }
                            } else if r.double_clicked() {
                                self.name = e.name.clone();
                                chosen = self.chosen();
                            } else if r.clicked() {
                                self.name = e.name.clone();
                            }
                        }
                    });
                if let Some(d) = enter {
                    self.enter(&d);
                }
                ui.horizontal(|ui| {
                    ui.label("name");
                    ui.add(egui::TextEdit::singleline(&mut self.name).desired_width(240.0));
                    let can = self
                        .chosen()
                        .is_some_and(|p| self.purpose == Purpose::SaveSession || p.is_file());
                    if ui
                        .add_enabled(can, egui::Button::new(self.purpose.action()))
                        .clicked()
                    {
                        chosen = self.chosen();
                    }
                    if ui.button("Cancel").clicked() {
                        *open = false;
                    }
                });
            });
        if !window_open || chosen.is_some() {
            *open = false;
        }
        chosen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("accelscope-fd-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        for f in ["b.obj", "A.NFF", "c.txt", ".hidden.obj", "s.json"] {
            std::fs::write(d.join(f), "").unwrap();
        }
        d
    }

    #[test]
    fn lists_folders_first_then_the_accepted_files_by_name() {
        let d = tmp("list");
        let names =
            |p| -> Vec<String> { list(&d, p).unwrap().into_iter().map(|e| e.name).collect() };
        assert_eq!(names(Purpose::OpenScene), ["sub", "A.NFF", "b.obj"]);
        assert_eq!(names(Purpose::LoadSession), ["sub", "s.json"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_folder_says_why_and_a_file_start_fills_the_name() {
        let d = tmp("start");
        let e = list(&d.join("nope"), Purpose::OpenScene).unwrap_err();
        assert!(e.contains("nope"), "{e}");
        let f = FileDialog::new(Purpose::OpenScene, &d.join("b.obj"));
        assert_eq!(f.name, "b.obj");
        assert_eq!(f.chosen(), Some(d.join("b.obj")));
        let mut f = FileDialog::new(Purpose::OpenScene, &d);
        f.enter(Path::new("sub"));
        assert!(f.dir.ends_with("sub") && f.error().is_none());
        assert!(f.entries().is_empty());
        f.enter(Path::new(".."));
        assert_eq!(f.entries().len(), 3);
        f.enter(&d.join("missing"));
        assert!(f.error().is_some());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
