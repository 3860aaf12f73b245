"""Files: HDF5 with units (:mod:`.hdf5`) laid out NeXus-style (:mod:`.nexus`),
the strip's branch files (:mod:`.branches`), the beam's (:mod:`.beam_branches`),
``traj.h5`` of ``solve dynamics`` (:mod:`.trajectory`), atomic writes
(:mod:`.atomic`), output-folder markers (:mod:`.output_path`), provenance
(:mod:`.provenance`), JSON-ready values
(:mod:`.jsonable`) and job records (:mod:`.job_record`)."""
