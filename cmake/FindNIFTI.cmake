# FindNIFTI: libniftiio and libznz (NIfTI-1 reading) as NIFTI::niftiio.
# Debian 12's own NIFTIConfig.cmake names libraries under <prefix>/lib that the
# package installs under <prefix>/lib/<arch>, so the libraries are found here.
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti)
find_library(NIFTI_NIFTIIO_LIBRARY niftiio)
find_library(NIFTI_ZNZ_LIBRARY znz)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(NIFTI REQUIRED_VARS NIFTI_NIFTIIO_LIBRARY NIFTI_ZNZ_LIBRARY NIFTI_INCLUDE_DIR)
if(NIFTI_FOUND AND NOT TARGET NIFTI::niftiio)
  find_package(ZLIB REQUIRED)
  add_library(NIFTI::znz UNKNOWN IMPORTED)
  set_target_properties(NIFTI::znz PROPERTIES IMPORTED_LOCATION ${NIFTI_ZNZ_LIBRARY}
    INTERFACE_INCLUDE_DIRECTORIES ${NIFTI_INCLUDE_DIR} INTERFACE_LINK_LIBRARIES ZLIB::ZLIB)
  add_library(NIFTI::niftiio UNKNOWN IMPORTED)
  set_target_properties(NIFTI::niftiio PROPERTIES IMPORTED_LOCATION ${NIFTI_NIFTIIO_LIBRARY}
    INTERFACE_INCLUDE_DIRECTORIES ${NIFTI_INCLUDE_DIR} INTERFACE_LINK_LIBRARIES "NIFTI::znz;m")
endif()
