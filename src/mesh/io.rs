//! Mesh files: OBJ, PLY (ascii + binary), OFF and STL in; OBJ and binary PLY out.
