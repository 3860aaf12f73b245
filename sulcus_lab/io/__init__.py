"""Files: HDF5 with units (:mod:`.hdf5`) laid out NeXus-style (:mod:`.nexus`),
branch files (:mod:`.branches`), atomic writes (:mod:`.atomic`), provenance
(:mod:`.provenance`), JSON-ready values (:mod:`.jsonable`) and job records
(:mod:`.job_record`)."""
