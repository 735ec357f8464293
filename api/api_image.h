/* Image header facts as JSON (`geomask info`, POST /v1/images). */
#ifndef GM_API_IMAGE_H
#define GM_API_IMAGE_H

#include <jansson.h>

#include <geomask/image.h>

/*
 * {"format": "png", "width": 512, "height": 512, "channels": 3, "source_channels": 3,
 *  "bit_depth": 8, "palette": false, "interlaced": false}
 * channels are those after decoding (3 RGB, 4 RGBA); source_channels those in the file
 * (1 gray, 2 gray + alpha, 3 RGB or palette colours, 4 RGBA or CMYK); interlaced means
 * Adam7 for PNG, progressive for JPEG. Returns a new reference, NULL when out of memory.
 */
json_t *api_image_info_json(const gm_image_info *info);

#endif
