// skyreg/util/cfitsio_api.h: cfitsio, loaded on first use (see shared_library.h for why).
// Included only by the cfitsio facades (image/fits_io.cc and fits_tiles.*, calibrate/wcs_io.cc);
// nothing else sees fitsio.h.
//
// Cfitsio() returns a table of pointers to exactly the cfitsio functions skyreg calls, each of
// its prototype's type (decltype of the declaration in fitsio.h, so every call is type-checked).
// The members carry cfitsio's own ff* names, and fitsio.h defines each fits_* name as a macro for
// its ff* function, so a call reads as usual: `Cfitsio().fits_close_file(file, &status)`.
// A function not in SKYREG_CFITSIO_FUNCTIONS is a compile error: add it to the list.
#pragma once

#include <fitsio.h>

namespace skyreg {

// ff* name of each fits_* call (fitsio.h), one X(name) each.
#define SKYREG_CFITSIO_FUNCTIONS(X)      \
  X(ffclos)   /* fits_close_file */      \
  X(ffcmsg)   /* fits_clear_errmsg */    \
  X(ffcpfl)   /* fits_copy_file */       \
  X(ffcrim)   /* fits_create_img */      \
  X(ffcrtb)   /* fits_create_tbl */      \
  X(ffdkey)   /* fits_delete_key */      \
  X(ffdkinit) /* fits_create_diskfile */ \
  X(ffdkopn)  /* fits_open_diskfile */   \
  X(ffgcno)   /* fits_get_colnum */      \
  X(ffgcrd)   /* fits_read_card */       \
  X(ffgcv)    /* fits_read_col */        \
  X(ffgdesll) /* fits_read_descriptll */ \
  X(ffgerr)   /* fits_get_errstatus */   \
  X(ffghadll) /* fits_get_hduaddrll */   \
  X(ffghsp)   /* fits_get_hdrspace */    \
  X(ffgidm)   /* fits_get_img_dim */     \
  X(ffgipr)   /* fits_get_img_param */   \
  X(ffgisz)   /* fits_get_img_size */    \
  X(ffgky)    /* fits_read_key */        \
  X(ffgkyn)   /* fits_read_keyn */       \
  X(ffgmsg)   /* fits_read_errmsg */     \
  X(ffgncl)   /* fits_get_num_cols */    \
  X(ffgnrwll) /* fits_get_num_rowsll */  \
  X(ffgpxv)   /* fits_read_pix */        \
  X(ffgtclll) /* fits_get_coltypell */   \
  X(ffmahd)   /* fits_movabs_hdu */      \
  X(ffpcom)   /* fits_write_comment */   \
  X(ffphis)   /* fits_write_history */   \
  X(ffpcl)    /* fits_write_col */       \
  X(ffppx)    /* fits_write_pix */       \
  X(ffprec)   /* fits_write_record */    \
  X(ffthdu)   /* fits_get_num_hdus */    \
  X(ffuky)    /* fits_update_key */      \
  X(fits_is_compressed_image)

struct CfitsioApi {
#define SKYREG_CFITSIO_MEMBER(name) decltype(&::name) name = nullptr;
  SKYREG_CFITSIO_FUNCTIONS(SKYREG_CFITSIO_MEMBER)
#undef SKYREG_CFITSIO_MEMBER
};

// The table, loaded once per process on the first call (thread-safe: a function-local static).
// Throws InputError when the library (SKYREG_CFITSIO_SONAME, from the build) or one of its
// functions is missing, naming it and "to read or write FITS files"; a failed load is retried
// on the next call.
const CfitsioApi& Cfitsio();

}  // namespace skyreg
