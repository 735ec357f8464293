/* Image header facts as JSON (api_image.h). */
#include <jansson.h>

#include "api_image.h"

json_t *api_image_info_json(const gm_image_info *info)
{
    /* one member per line reads as the document it makes */
    /* clang-format off */
    return json_pack("{s:s, s:I, s:I, s:i, s:i, s:i, s:b, s:b}",
                     "format", gm_image_format_name(info->format),
                     "width", (json_int_t)info->width,
                     "height", (json_int_t)info->height,
                     "channels", info->channels,
                     "source_channels", info->source_channels,
                     "bit_depth", info->source_bit_depth,
                     "palette", info->palette != 0,
                     "interlaced", info->interlaced != 0);
    /* clang-format on */
}
