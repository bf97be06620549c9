//! The registry as a value: the built-in models, a model added with
//! another's problem definitions or with none, the current registry a
//! program installs, and `cube new`'s refusals. (One file of its own: the
//! installed registry is the process's.)

use std::process::Command;

use inertia_cube::models;
use inertia_cube::problems::LookupError;
use inertia_cube::registry::{Family, Registry};

#[test]
fn models_and_their_problems_come_from_the_registry_a_program_installs() {
    let builtin = Registry::builtin();
    let names: Vec<&str> = builtin.models().iter().map(|m| m.name).collect();
    assert_eq!(names, ["cube2d", "cube2d_brake", "cube2d_offset", "cube2d_rect", "hopper2d"]);
    assert_eq!((builtin.default_model(), builtin.default_model_for("jump-up"), builtin.default_model_for("roll")), ("cube2d", "cube2d_brake", "cube2d"));
    let e = builtin.model("hexbot").unwrap_err();
    assert!(matches!(&e, LookupError::UnknownModel { name, registered } if name == "hexbot" && registered.contains(&"cube2d_rect")), "{e:?}");
    assert_eq!(e.to_string(), "unknown model \"hexbot\"; the registered models are cube2d, cube2d_brake, cube2d_offset, cube2d_rect, hopper2d");

    // A registry of one's own: the rectangle without problem definitions,
    // the hopper with the cube family's (its problems then say why they
    // cannot be posed on it).
    let rect = builtin.model("cube2d_rect").unwrap();
    let hopper = builtin.model("hopper2d").unwrap();
    let own = Registry::empty().with_model(rect, None).with_model(models::ALL[0], Some(inertia_cube::problems::cube::FAMILY));
    assert_eq!(own.default_model(), "cube2d_rect", "the first model added");
    assert!(own.problems(rect).is_empty());
    assert_eq!(own.problem(rect, "swing-up").err().unwrap(), LookupError::NoProblems { model: "cube2d_rect" });
    assert!(own.problem(rect, "swing-up").err().unwrap().to_string().contains("no trajectory-optimization problems"));
    assert_eq!(own.balancing(rect).err().unwrap(), LookupError::NoBalanceTask { model: "cube2d_rect" });
    let own = own.with_model_like(hopper, "cube2d").unwrap().with_default_model("hopper2d");
    assert!(own.problems(hopper).iter().any(|p| p.name() == "swing-up"));
    match own.problem(hopper, "nothing").err().unwrap() {
        LookupError::NotAProblem { name, model, has } => assert!(name == "nothing" && model == "hopper2d" && has.contains(&"swing-up"), "{has:?}"),
        e => panic!("{e:?}"),
    }
    assert!(matches!(Registry::empty().with_model_like(hopper, "cube2d").unwrap_err(), LookupError::UnknownModel { .. }));
    let no_family = Registry::empty().with_model(rect, None).with_model_like(hopper, "cube2d_rect").unwrap_err();
    assert_eq!(no_family, LookupError::NothingToShare { like: "cube2d_rect".into(), model: "hopper2d" });
    assert!(no_family.to_string().contains("no problem definitions"), "{no_family}");

    // Installed, it is what every look-up by name uses.
    let mine = Registry::empty().with_model(hopper, Some(Family { problems: inertia_cube::problems::hopper::PROBLEMS, balance: None }));
    mine.install();
    assert!(models::by_name("cube2d").unwrap_err().to_string().contains("the registered models are hopper2d"));
    assert_eq!(models::default_name(), "hopper2d");
    assert!(inertia_cube::problems::balancing(hopper).is_err());
    Registry::builtin().install();
    assert!(models::by_name("cube2d").is_ok());
}

#[test]
fn cube_new_refuses_what_it_cannot_make_a_crate_of() {
    let cube = env!("CARGO_BIN_EXE_cube");
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(cube).args(args).output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let target = dir.path().join("crate");
    let target = target.to_str().unwrap();
    let (code, err) = run(&["new", target]);
    assert!(code == Some(1) && err.contains("needs `--model FILE.py`"), "{err}");
    let bad_name = dir.path().join("Hex-Bot.py");
    std::fs::write(&bad_name, "").unwrap();
    let (code, err) = run(&["new", target, "--model", bad_name.to_str().unwrap()]);
    assert!(code == Some(1) && err.contains("lower-case letters"), "{err}");
    let model = dir.path().join("hexbot.py");
    std::fs::write(&model, "").unwrap();
    let (code, err) = run(&["new", target, "--model", model.to_str().unwrap(), "--like", "hexbot"]);
    assert!(code == Some(1) && err.contains("invalid `--like`"), "{err}");
    std::fs::create_dir_all(dir.path().join("crate")).unwrap();
    std::fs::write(dir.path().join("crate/keep.txt"), "mine").unwrap();
    let (code, err) = run(&["new", target, "--model", model.to_str().unwrap(), "--like", "cube2d"]);
    assert!(code == Some(1) && err.contains("is not empty"), "{err}");
    assert_eq!(std::fs::read_to_string(dir.path().join("crate/keep.txt")).unwrap(), "mine", "nothing of the user's is touched");
}
