"""Files in and out: EXR label maps, OBJ/PLY meshes, photos, webdataset shards, and the
atomic writes every writer goes through. Import from the module (``foot.io.exr``); this
package re-exports nothing."""
