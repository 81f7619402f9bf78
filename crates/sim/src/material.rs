//! Elasto-plastic materials, one TOML file each (`crates/sim/materials/*.toml`, or any file of the same keys).
use serde::Deserialize;
use std::path::Path;

/// A material: fixed-corotated elasticity and von Mises plasticity.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name, for messages and recordings.
    pub name: String,
    /// Young's modulus, Pa.
    pub youngs_modulus: f32,
    /// Poisson's ratio, in [0, 0.5).
    pub poisson_ratio: f32,
    /// Von Mises yield stress, Pa: the deviatoric Hencky strain is returned to `yield_stress / (2 mu)`.
    pub yield_stress: f32,
    /// Density, kg/m^3.
    pub density: f32,
    /// Coulomb friction against the table.
    #[serde(default = "default_friction")]
    pub table_friction: f32,
    /// Coulomb friction against the tools.
    #[serde(default = "default_tool_friction")]
    pub tool_friction: f32,
    /// What the material stands for (free text).
    #[serde(default)]
    pub description: String,
}

fn default_friction() -> f32 {
    1.5
}

fn default_tool_friction() -> f32 {
    0.9
}

impl Material {
    /// The shear modulus mu and Lame's lambda.
    pub fn lame(&self) -> (f32, f32) {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        (e / (2.0 * (1.0 + nu)), e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)))
    }

    /// Checks the values: positive moduli and density, Poisson's ratio in [0, 0.5), non-negative frictions.
    pub fn validate(&self) -> Result<(), crate::SimError> {
        let bad = |what: &'static str, value: f32, range: &'static str| {
            Err(crate::SimError::BadMaterial { name: self.name.clone(), what, value, range })
        };
        for (what, v) in [("youngs_modulus", self.youngs_modulus), ("density", self.density)] {
            if !(v > 0.0) || !v.is_finite() {
                return bad(what, v, "> 0");
            }
        }
        if !(self.yield_stress >= 0.0) || !self.yield_stress.is_finite() {
            return bad("yield_stress", self.yield_stress, ">= 0");
        }
        if !(0.0..0.5).contains(&self.poisson_ratio) {
            return bad("poisson_ratio", self.poisson_ratio, "0 ..< 0.5");
        }
        for (what, v) in [("table_friction", self.table_friction), ("tool_friction", self.tool_friction)] {
            if !(v >= 0.0) || !v.is_finite() {
                return bad(what, v, ">= 0");
            }
        }
        Ok(())
    }

    /// Parses and validates TOML text; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Self, crate::SimError> {
        let m: Self = toml::from_str(text)
            .map_err(|e| crate::SimError::MaterialFile { path: source.into(), reason: e.to_string() })?;
        m.validate()?;
        Ok(m)
    }

    /// Reads a material file.
    pub fn load(path: &Path) -> Result<Self, crate::SimError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| crate::SimError::MaterialFile { path: path.display().to_string(), reason: e.to_string() })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// One of the shipped materials by name: `dough`, `play_doh`, `air_dry_clay`, `model_foam`, and `filling` (the
    /// dumpling's, [`crate::Mpm::add_filling`]).
    pub fn builtin(name: &str) -> Result<Self, crate::SimError> {
        let text = match name {
            "dough" => include_str!("../materials/dough.toml"),
            "play_doh" => include_str!("../materials/play_doh.toml"),
            "air_dry_clay" => include_str!("../materials/air_dry_clay.toml"),
            "model_foam" => include_str!("../materials/model_foam.toml"),
            "filling" => include_str!("../materials/filling.toml"),
            "filling_paste" => include_str!("../materials/filling_paste.toml"),
            _ => return Err(crate::SimError::UnknownMaterial(name.into())),
        };
        Self::from_toml(text, name)
    }

    /// A shipped material by name ([`Material::builtin`]), or else a TOML file at that path ([`Material::load`]).
    pub fn named_or_file(name_or_path: &str) -> Result<Self, crate::SimError> {
        match Self::builtin(name_or_path) {
            Err(crate::SimError::UnknownMaterial(_)) if Path::new(name_or_path).is_file() => {
                Self::load(Path::new(name_or_path))
            }
            r => r,
        }
    }

    /// The names [`Material::builtin`] knows.
    pub const BUILTIN: [&'static str; 6] =
        ["dough", "play_doh", "air_dry_clay", "model_foam", "filling", "filling_paste"];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load_and_differ() {
        let all: Vec<Material> = Material::BUILTIN.iter().map(|n| Material::builtin(n).unwrap()).collect();
        for (m, n) in all.iter().zip(Material::BUILTIN) {
            assert_eq!(m.name, n);
            let (mu, lam) = m.lame();
            assert!(mu > 0.0 && lam >= 0.0);
        }
        assert!(all.windows(2).all(|w| w[0] != w[1]));
    }

    #[test]
    fn bad_files_are_clear_errors() {
        let good = include_str!("../materials/dough.toml");
        let unknown = format!("{good}\nelasticity = 3\n");
        let e = Material::from_toml(&unknown, "x.toml").unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("elasticity"), "{e}");
        let bad = good.replace("poisson_ratio = 0.45", "poisson_ratio = 0.7");
        assert!(matches!(Material::from_toml(&bad, "x"), Err(crate::SimError::BadMaterial { .. })));
        assert!(matches!(Material::builtin("cheese"), Err(crate::SimError::UnknownMaterial(_))));
        assert!(matches!(Material::load(Path::new("/nonexistent.toml")), Err(crate::SimError::MaterialFile { .. })));
        // a name or a file: an unknown name that is no file either stays an unknown material
        assert!(matches!(Material::named_or_file("cheese"), Err(crate::SimError::UnknownMaterial(_))));
        let dir = std::env::temp_dir().join(format!("robocook-material-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("stiff.toml");
        std::fs::write(&file, good.replace("youngs_modulus = 20000.0", "youngs_modulus = 40000.0")).unwrap();
        let stiff = Material::named_or_file(file.to_str().unwrap()).unwrap();
        assert_eq!(stiff.youngs_modulus, 40000.0);
        assert_eq!(Material::named_or_file("dough").unwrap(), Material::builtin("dough").unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
