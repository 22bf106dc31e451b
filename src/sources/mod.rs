//! Offline mesh sources, apart from the geometry in [`crate::mesh`]: the ShapeNet-like
//! mesh library reader ([`library`]), the real library's fixed split into database,
//! validation and test parts ([`split`]) and, with feature `catalog`, the Sweet Home 3D
//! catalog importer (`catalog`, `import-catalog`) and the importer of vehicles from three
//! Debian game-data packages (`vehicles`, `import-vehicles`). The dataset and database builders
//! and the trainer read shapes through here. Imports: `mesh`, `conventions`, `vec3`.

#[cfg(feature = "catalog")]
pub mod catalog;
pub mod library;
pub mod split;
#[cfg(feature = "catalog")]
pub mod vehicles;
